name: bad
seeds: [1, 2, 1]
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:8 seeds: seeds must be unique
