name: bad
environments:
  - preset: cheetah-run
    robustness:
      thigh_gear: {kind: gear, actuators: [bthigh, bthihg], mode: scale, range: [0.5, 1.5]}
algorithms: [random]
# expect: 5:52 unknown actuator 'bthihg' (did you mean 'bthigh'?)
