name: bad
environments:
  - {id: "cart\u200Bpole", preset: cartpole-swingup}
algorithms: [random]
# expect: 3:10 id: a label must not hold invisible or direction-changing characters (U+200B ZERO WIDTH SPACE)
