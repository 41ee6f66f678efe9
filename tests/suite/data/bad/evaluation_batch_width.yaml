name: bad
environments: [cartpole-swingup]
algorithms: [random]
evaluation:
  batch_width: 0
# expect: 5:16 batch_width: Input should be greater than 0
profiles:
  wide: {evaluation: {batch_width: 4096}}
# expect: 8:36 batch_width: Input should be less than or equal to 1024
