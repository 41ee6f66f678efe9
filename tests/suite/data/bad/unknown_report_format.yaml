name: bad
environments: [cartpole-swingup]
algorithms: [random]
report: {reference: random, formats: [markdown, pdff]}
# expect: 4:49 report.formats: unknown reporter 'pdff'; known: csv, figures, html, latex, markdown,
