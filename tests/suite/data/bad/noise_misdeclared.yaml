name: bad
environments:
  - preset: cartpole-swingup
    robustness:
      obs_noise: {kind: observation_noise, mode: scale, range: [0, 0.1]}
      cart_damping: {kind: mass, body: cart, joints: [slider], range: [1, 2]}
  - preset: cheetah-run
    robustness:
      noise_a: {kind: action_noise, range: [0, 0.1]}
      noise_b: {kind: action_noise, range: [0, 0.2]}
algorithms: [random]
# expect: 5:50 robustness.obs_noise.mode: observation_noise has no nominal value to scale
# expect: 6:54 robustness.cart_damping.joints: joints is for kind: damping, not kind: mass
# expect: 10:23 action_noise is already declared as 'noise_a': one sigma per noise
