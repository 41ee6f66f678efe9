name: bad
environments: [cartpole-swingup]
algorithms: [random]
profiles:
  quick:
    environments: [cartpol-swingup]
# expect: 6:20 profile 'quick': unknown environment 'cartpol-swingup' (did you mean
