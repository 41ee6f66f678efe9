name: bad
environments:
  - {preset: cheetah-run, id: cheetah-nr, adversary: {kind: action, mode: noisy, alpha: 0.1}}
algorithms: [force-curriculum]
# expect: 4:14 algorithm 'force-curriculum' cannot train against environment 'cheetah-nr'
