name: bad
environments: [cartpole-swingup]
algorithms: [random]
profiles:
  default: {seeds: 1}
# expect: 5:3 profile name 'default': 'default' is the suite without a profile; name this one otherwise
