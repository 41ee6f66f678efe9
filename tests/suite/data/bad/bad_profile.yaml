# expect: 8:26 budget.iterations: Input should be greater than 0
# profile: quick
name: bad
environments: [cartpole-swingup]
algorithms: [random]
profiles:
  quick:
    budget: {iterations: 0}
