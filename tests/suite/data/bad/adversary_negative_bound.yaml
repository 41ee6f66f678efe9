name: bad
environments:
  - {preset: cheetah-run, id: cheetah-obs, adversary: {kind: observation, bound: -0.1}}
algorithms: [rarl]
# expect: 3:82 adversary.bound: Input should be greater than or equal to 0
