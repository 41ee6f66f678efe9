name: bad
seeds: [1000000000000000000000000000000]
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:8 seeds: Input should be a valid integer
# expect: 2:9 seeds.0: Input should be less than or equal to 2147483647
