# expect: 3:22 budget.iterations: Input should be greater than 0
name: bad
budget: {iterations: -1}
environments: [cartpole-swingup]
algorithms: [random]
