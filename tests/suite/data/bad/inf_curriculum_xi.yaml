name: bad
environments: [cartpole-swingup]
algorithms:
  - name: qarl
    curriculum: {name: self-paced-gamma, params: {xi: -.inf}}
# expect: 5:55 xi: Input should be a finite number
