# expect: 5:1 unknown key 'budgt' (did you mean 'budget'?)
# expect: 7:5 unknown environment 'cheetah-rn' (did you mean 'cheetah-run'?)
# expect: 8:14 unknown algorithm 'randomm' (did you mean 'random'?)
# expect: 5:1 missing required key 'name'
budgt: {iterations: 3}
environments:
  - cheetah-rn
algorithms: [randomm]
