name: bad
environments: [cartpole-swingup]
algorithms: [random, sac]
exclude:
  - {algorithm: [sac, rarll]}
# expect: 5:23 exclude: unknown algorithm 'rarll'; known: random, sac
