name: bad
environments:
  - {preset: cheetah-run, id: cheetah-nr, adversary: {kind: action, mode: noisy, alpha: 1.5}}
algorithms: [rarl]
# expect: 3:89 adversary.alpha: Input should be less than or equal to 1
