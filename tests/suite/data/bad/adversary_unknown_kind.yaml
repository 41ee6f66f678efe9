name: bad
environments:
  - {preset: cheetah-run, id: cheetah-x, adversary: {kind: acton, alpha: 0.1}}
algorithms: [sac]
# expect: 3:60 unknown adversary kind 'acton' (did you mean 'action'?)
