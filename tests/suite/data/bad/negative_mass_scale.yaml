name: bad
environments:
  - preset: cartpole-swingup
    robustness:
      pole_mass: {kind: mass, body: pole_1, mode: scale, range: [-0.5, 1.5], points: 3}
algorithms: [random]
# expect: 5:65 robustness.pole_mass.range: a mass (or mass scale) must be positive, the range starts at -0.5
