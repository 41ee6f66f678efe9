name: bad
environments: [cartpole-swingup]
algorithms:
  - {name: random, label: "ran\e[31mdom"}
# expect: 4:27 control character '\x1b' in a string (write it out, or drop it)
