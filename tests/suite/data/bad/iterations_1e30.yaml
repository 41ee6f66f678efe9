name: bad
budget: {iterations: 1000000000000000000000000000000}
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:22 budget.iterations: Input should be less than or equal to 1000000
