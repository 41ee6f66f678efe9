# expect: 4:11 invalid YAML
name: bad
environments: [cartpole-swingup
algorithms: [random]
