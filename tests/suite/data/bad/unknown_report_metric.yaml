name: bad
environments: [cartpole-swingup]
algorithms: [random]
report: {reference: random, metric: iqmm}
# expect: 4:37 report.metric: unknown metric 'iqmm' (did you mean 'iqm'?); known: iqm, mean, median
