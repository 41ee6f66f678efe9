# expect: 6:24 adversary.bodies.torso.0: Input should be 'x', 'y', 'z', 'tx', 'ty' or 'tz'
name: bad
environments:
  - dm_control: cheetah/run
    adversary:
      bodies: {torso: [w]}
algorithms: [random]
