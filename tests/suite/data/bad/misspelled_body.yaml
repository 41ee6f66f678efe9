# expect: 6:28 unknown body 'torsoo' (did you mean 'torso'?)
name: bad
environments:
  - dm_control: cheetah/run
    adversary:
      bodies: {torso: [x], torsoo: [x, z]}
      bound: 1.0
algorithms: [random]
