name: bad
environments:
  - preset: cartpole-swingup
    robustness: {cart_mass: {range: [0, 2]}}
algorithms: [random]
# expect: 4:37 robustness.cart_mass.range: a mass (or mass scale) must be positive, the range starts at 0
