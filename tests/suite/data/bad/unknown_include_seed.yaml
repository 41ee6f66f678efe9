name: bad
seeds: 3
environments: [cartpole-swingup]
algorithms: [random]
include:
  - {seed: 7}
# expect: 6:12 include: seed 7 is not one of the suite's seeds
