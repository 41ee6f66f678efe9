name: bad
environments: [cartpole-swingup]
algorithms:
  - {name: random, label: a/b}
# expect: 4:27 label: a label must not hold '/', '\' or a line break, nor be '.' or '..'
