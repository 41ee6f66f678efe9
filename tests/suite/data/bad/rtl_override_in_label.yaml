name: bad
environments: [cartpole-swingup]
algorithms:
  - {name: random, label: "ran\u202Edom"}
# expect: 4:27 label: a label must not hold invisible or direction-changing characters (U+202E RIGHT-TO-LEFT OVERRIDE)
