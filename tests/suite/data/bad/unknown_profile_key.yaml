name: bad
environments: [cartpole-swingup]
algorithms: [random]
profiles:
  quick: {seedz: 1}
# expect: 5:11 unknown key 'seedz' in profile 'quick' (did you mean 'seeds'?)
