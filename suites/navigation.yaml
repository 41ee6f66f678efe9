# Quadruped navigation against wind (PAPER.md): reach the goal at (10, 0) through a 2 x 6 m patch of
# wind along +y; the adversary sets the wind level; evaluation sweeps the wind up to 4x the training
# level, where QARL reportedly holds and RARL collapses.
name: navigation
seeds: 5
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}
environments: [quadruped-navigation-wind]
algorithms:
  - sac
  - rarl
  - {name: qarl, label: qarl, curriculum: {name: self-paced-gamma, xi: 100}}
evaluation: {episodes: 20, sweeps: true, grid: false}
report: {reference: sac}
profiles:
  paper: {}
  quick:
    seeds: 2
    budget: {iterations: 5, episodes_per_phase: 2}
    evaluation: {episodes: 3}
