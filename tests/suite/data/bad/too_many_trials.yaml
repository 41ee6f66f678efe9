name: bad
seeds: 1000
environments: [cartpole-swingup, cartpole-balance, pendulum-swingup]
algorithms: [random, sac, rarl, qarl, force-curriculum, mixedne-ld, cat]
# expect: 2:8 the suite has 21 configurations x 1000 seeds, more than 20000 trials: split it, or use
