name: bad
environments:
  - preset: cheetah-run
    robustness: {friction: {range: [1.3, 0.1]}}
algorithms: [random]
# expect: 4:36 robustness.friction.range: the range runs from low to high: write [0.1, 1.3]
