name: bad
environments: [cartpole-swingup]
algorithms: [random]
evaluation: {episodes: 1000000000000}
# expect: 4:24 episodes: Input should be less than or equal to 10000
