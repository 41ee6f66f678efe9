name: bad
environments: [cartpole-swingup]
algorithms: [rarl]
evaluation:
  threats: [force, observaton]
# expect: 5:20 unknown adversary kind 'observaton' (did you mean 'observation'?)
