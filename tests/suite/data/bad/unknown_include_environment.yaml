name: bad
environments: [cartpole-swingup, cheetah-run]
algorithms: [random]
include:
  - {environment: cartpole-swingpu}
# expect: 5:19 include: unknown environment 'cartpole-swingpu' (did you mean 'cartpole-swingup'?);
