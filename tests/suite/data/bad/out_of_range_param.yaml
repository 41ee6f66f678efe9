# expect: 6:19 low: Input should be greater than or equal to -1
name: bad
environments: [cartpole-swingup]
algorithms:
  - name: random
    params: {low: -3}
