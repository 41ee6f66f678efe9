name: bad
environments:
  - preset: cartpole-swingup
    robustness: {pole_mass: {points: 1}}
algorithms: [random]
# expect: 4:38 robustness.pole_mass.points: 1 evaluates only the low end 0.05; both ends need points >=
