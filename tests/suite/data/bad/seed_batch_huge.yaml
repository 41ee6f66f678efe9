name: bad
seed_batch: 100000
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:13 seed_batch: Input should be less than or equal to 1024; or Input should be 'auto'
