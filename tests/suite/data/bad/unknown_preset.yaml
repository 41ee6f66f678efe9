# expect: 4:5 unknown environment 'cartpole-swingupp' (did you mean 'cartpole-swingup'?)
name: bad
environments:
  - cartpole-swingupp
algorithms: [random]
