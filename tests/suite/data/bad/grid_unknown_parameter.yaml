name: bad
environments: [cartpole-swingup]
algorithms: [random]
evaluation: {grid: [pole_mass, torso_mass]}
# expect: 4:20 evaluation.grid of 'cartpole-swingup' names 'torso_mass', not a robustness parameter
