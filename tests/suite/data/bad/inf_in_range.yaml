name: bad
environments:
  - preset: cartpole-swingup
    robustness: {pole_mass: {range: [0.5, .inf]}}
algorithms: [random]
# expect: 4:43 robustness.pole_mass.range.1: Input should be a finite number
