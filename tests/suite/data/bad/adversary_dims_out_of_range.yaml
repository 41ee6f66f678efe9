name: bad
environments:
  - preset: cheetah-run
    id: cheetah-obs
    adversary:
      kind: observation
      bound: 0.1
      dims: [0, 3, 17]
algorithms: [rarl]
# expect: 8:7 index 17 out of range: the task has 17 observation dimensions
