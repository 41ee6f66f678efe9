# finger-spin beside the built-ins, at a budget of seconds (CI):
#   qarl-bench run examples/qarl-bench-finger-spin/smoke.yaml && qarl-bench report runs/finger-smoke-default
name: finger-smoke
seeds: 1
budget: {iterations: 2, episodes_per_phase: 1, horizon: 30, checkpoint_every: 1}
environments:
  - preset: finger-spin
    robustness: {spinner_mass: {points: 3}, finger_mass: {points: 3}}
algorithms:
  - {name: sac, params: {hidden: [16], batch_size: 16, learning_starts: 20, actor_starts: 20}}
  - {name: rarl, params: {hidden: [16], batch_size: 16, learning_starts: 20, actor_starts: 20}}
  - {name: qarl, params: {hidden: [16], batch_size: 16, learning_starts: 20, actor_starts: 20}}
evaluation: {episodes: 1, curve_episodes: 1, grid: false}
