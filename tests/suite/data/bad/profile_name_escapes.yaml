name: bad
environments: [cartpole-swingup]
algorithms: [random]
profiles:
  /../../../../tmp/x: {seeds: 1}
# expect: 5:3 profile name '/../../../../tmp/x': use letters, digits, '_', '-' and '.' (it names a
