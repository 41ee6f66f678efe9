name: bad
environments:
  - dm_control: cartpole/swingup
    adversary: {kind: action, alpha: 0.1}
algorithms: [rarl]
evaluation:
  threats: [action, force, {kind: observation, dims: [9]}]
# expect: 7:21 for environment 'cartpole-swingup': environment 'cartpole-swingup' declares no force adversary
# expect: 7:28 for environment 'cartpole-swingup': dims.0: index 9 out of range
