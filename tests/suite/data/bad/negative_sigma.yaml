name: bad
environments:
  - preset: cartpole-swingup
    robustness:
      obs_noise: {kind: observation_noise, range: [-0.1, 0.1]}
      act_noise:
        kind: action_noise
        range: [-0.2, 0.2]
      gravity: {kind: gravity, range: [-1, 9.81]}
      gear: {kind: gear, mode: scale, range: [-1, 1]}
algorithms: [random]
# expect: 5:51 robustness.obs_noise.range: a noise sigma cannot be negative, the range starts at -0.1
# expect: 8:16 robustness.act_noise.range: a noise sigma cannot be negative, the range starts at -0.2
# expect: 9:39 robustness.gravity.range: a gravity (or gravity scale) cannot be negative
# expect: 10:46 robustness.gear.range: a gear (or gear scale) cannot be negative
