name: bad
environments:
  - {preset: cartpole-swingup, adversary: false}
algorithms: [rarl]
# expect: 4:14 algorithm 'rarl' needs an adversary, but environment 'cartpole-swingup' declares none
