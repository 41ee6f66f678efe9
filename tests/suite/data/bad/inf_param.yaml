name: bad
environments: [cartpole-swingup]
algorithms:
  - name: sac
    params: {tau: .inf}
# expect: 5:19 tau: Input should be a finite number
