# expect: 2:7 unsupported tag
name: !!python/object/apply:os.system ["echo pwned"]
environments: [cartpole-swingup]
algorithms: [random]
