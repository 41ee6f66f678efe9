# expect: 6:14 unknown key 'lowe' (did you mean 'low'?)
name: bad
environments: [cartpole-swingup]
algorithms:
  - name: random
    params: {lowe: 0.5}
