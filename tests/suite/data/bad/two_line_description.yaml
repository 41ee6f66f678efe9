name: bad
description: "one\nand two"
environments: [cartpole-swingup]
algorithms: [random]
# expect: 2:14 description: one line (the report shows it in a heading)
