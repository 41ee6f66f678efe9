# The QARL curriculum ablations (PAPER.md): the self-paced Gamma teacher ("Auto") against a linear
# schedule, a point schedule and reduced sampling; heterogeneous against homogeneous temperatures;
# the performance threshold xi.
name: ablations
seeds: 5
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}
# The threshold xi of the teachers is per task (PAPER.md: 10 by default, 1 on hopper), stated on the
# environment; auto, point and reduced take it, the xi ablation's curricula set their own.
environments: [cheetah-run, walker-walk, {preset: hopper-hop, curriculum: {xi: 1}}, cartpole-swingup]

curricula:
  auto: {name: self-paced-gamma}
  linear: {name: linear}
  point: {name: point}
  reduced: {name: reduced-sampling}
  xi-1: {name: self-paced-gamma, xi: 1}
  xi-30: {name: self-paced-gamma, xi: 30}

algorithms:
  - sac
  - {name: qarl, label: qarl, curriculum: [auto, linear, point, reduced, xi-1, xi-30]}
  - {name: qarl, label: qarl-homogeneous, params: {homogeneous: true}, curriculum: auto}

evaluation: {episodes: 20, sweeps: true, grid: false}
report: {reference: sac}

profiles:
  paper: {}
  quick:
    seeds: 2
    budget: {iterations: 10, episodes_per_phase: 2}
    environments: [cartpole-swingup]
    evaluation: {episodes: 3}
