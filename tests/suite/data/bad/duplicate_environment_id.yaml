name: bad
environments: [cartpole-swingup, cartpole-swingup]
algorithms: [random]
# expect: 2:34 two environments share the id 'cartpole-swingup': give one an id:
