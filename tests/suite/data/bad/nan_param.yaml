name: bad
environments: [cartpole-swingup]
algorithms:
  - name: sac
    params: {actor_lr: .nan}
# expect: 5:24 actor_lr: Input should be a finite number
