name: bad
environments:
  - preset: cartpole-swingup
    robustness: {pole_mass: {points: 1000000000}}
algorithms: [random]
# expect: 4:38 robustness.pole_mass.points: Input should be less than or equal to 1000
