name: bad
budget: {horizon: 1000000000000000000}
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:19 budget.horizon: Input should be less than or equal to 1000000
