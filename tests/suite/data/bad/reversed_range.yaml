name: bad
environments:
  - preset: cartpole-swingup
    robustness: {pole_mass: {range: [9, 3]}}
algorithms: [random]
# expect: 4:37 robustness.pole_mass.range: the range runs from low to high: write [3, 9]
