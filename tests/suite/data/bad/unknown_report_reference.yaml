name: bad
environments: [cartpole-swingup]
algorithms: [random]
report: {reference: sacc}
# expect: 4:21 report.reference: unknown algorithm label 'sacc'; known: random
