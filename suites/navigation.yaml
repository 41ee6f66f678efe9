# Quadruped navigation against wind (PAPER.md): reach the goal at (10, 0) through a 2 x 6 m patch of
# wind along +y; the adversary sets the wind level; evaluation sweeps the wind up to 4x the training
# level, where QARL reportedly holds and RARL collapses.
name: navigation
seeds: 5
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}
# xi = 100 (the authors'): the task pays up to 5 per step, so a discounted return up to 496.7.
environments: [{preset: quadruped-navigation-wind, curriculum: {xi: 100}}]
algorithms:
  - sac
  - rarl
  - {name: qarl, label: qarl, curriculum: self-paced-gamma}
evaluation: {episodes: 20, sweeps: true, grid: false}
report: {reference: sac}
profiles:
  paper: {}
  quick:
    seeds: 2
    budget: {iterations: 5, episodes_per_phase: 2}
    evaluation: {episodes: 3}
