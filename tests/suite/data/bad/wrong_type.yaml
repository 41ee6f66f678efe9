# expect: 3:8 seeds
name: bad
seeds: five
environments: [cartpole-swingup]
algorithms: [random]
