# expect: 4:1 unknown key 'seed' (did you mean 'seeds'?)
name: bad
environments: [cartpole-swingup]
seed: 3
algorithms: [random]
