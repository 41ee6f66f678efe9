name: bad
environments:
  - preset: cheetah-run
    robustness: {friction: {range: [-0.1, 1.0]}}
algorithms: [random]
# expect: 4:28 robustness.friction: a friction (or friction scale) cannot be negative, the range starts
