name: bad
environments:
  - preset: cheetah-run
    robustness: {friction: {range: [-0.1, 1.0]}}
algorithms: [random]
# expect: 4:36 robustness.friction.range: a friction (or friction scale) cannot be negative, the range starts
