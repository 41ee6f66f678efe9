name: bad
seeds: 1000000000000
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:8 seeds: Input should be less than or equal to 1000; or Input should be a valid list
