# The plugin beside the built-ins it is compared with, at a budget of seconds (CI):
#   qarl-bench run examples/qarl-bench-domain-randomization/smoke.yaml && qarl-bench report runs/dr-smoke-default
name: dr-smoke
seeds: 1
budget: {iterations: 2, episodes_per_phase: 1, horizon: 30, checkpoint_every: 1}
environments:
  - preset: cartpole-swingup
    robustness: {pole_mass: {points: 3}, cart_mass: null}  # null drops a preset's parameter
algorithms:
  - {name: sac, params: {hidden: [16], batch_size: 16, learning_starts: 20, actor_starts: 20}}
  - {name: qarl, params: {hidden: [16], batch_size: 16, learning_starts: 20, actor_starts: 20}}
  - {name: dr-sac, params: {hidden: [16], batch_size: 16, learning_starts: 20, actor_starts: 20}}
evaluation: {episodes: 1, curve_episodes: 1, grid: false}
