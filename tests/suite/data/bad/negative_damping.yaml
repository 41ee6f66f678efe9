name: bad
environments:
  - preset: hopper-hop
    robustness:
      damping: {kind: damping, mode: scale, range: [-1, 2], points: 3}
algorithms: [random]
# expect: 5:52 robustness.damping.range: a damping (or damping scale) cannot be negative, the range starts at -1
