name: bad
environments:
  - preset: walker-walk
    robustness:
      knee_damping: {kind: damping, joints: [right_kne], range: [0, 5]}
algorithms: [random]
# expect: 5:46 unknown joint 'right_kne' (did you mean 'right_knee'?)
