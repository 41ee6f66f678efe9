# expect: 3:8 seeds
name: bad
seeds: 0
environments: [cartpole-swingup]
algorithms: [random]
