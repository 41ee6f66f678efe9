name: bad
environments:
  - {preset: cheetah-run, id: cheetah-nr, adversary: {kind: action, mode: noisy, alpha: 0.1}}
algorithms:
  - {name: mixedne-ld, params: {adversary_bound: task}}
# expect: 5:33 'task' takes the bound of a force adversary
