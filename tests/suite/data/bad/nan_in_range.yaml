name: bad
environments:
  - preset: cartpole-swingup
    robustness: {cart_mass: {range: [.nan, 1.5]}}
algorithms: [random]
# expect: 4:38 robustness.cart_mass.range.0: Input should be a finite number
