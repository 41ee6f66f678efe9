# expect: 5:5 unknown algorithm 'randon' (did you mean 'random'?)
name: bad
environments: [cartpole-swingup]
algorithms:
  - randon
