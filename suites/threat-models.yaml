# Threat models beyond forces (docs/threat-models.md): SAC, RARL and QARL on cheetah-run, walker-walk
# and hopper-hop, the two-player algorithms each trained against forces (the presets' adversaries),
# NR-MDP actions (Tessler et al. 2019) and observation perturbations (SA-MDP / ATLA, Zhang et al.
# 2020, 2021); every trained protagonist evaluated against all three, with a uniformly random
# adversary at the bound and a best response of each kind. The report's robustness matrix: rows
# algorithm x trained-against kind, columns evaluated-against kind x {nominal, random, best response}.
#
#   qarl-bench plan suites/threat-models.yaml --profile quick   # the estimate: under 20 min on 2 cores
#   qarl-bench run suites/threat-models.yaml --profile smoke    # seconds (tests)
#   qarl-bench run suites/threat-models.yaml --profile paper    # a cluster's worth
name: threat-models
description: SAC, RARL and QARL trained and evaluated against forces, actions and observations
seeds: 5
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}

environments:
  - cheetah-run
  - {preset: cheetah-run, id: cheetah-run-action, adversary: {kind: action, mode: noisy, alpha: 0.1}}
  - {preset: cheetah-run, id: cheetah-run-observation,
     adversary: {kind: observation, bound: 0.1, scale: std}}
  - walker-walk
  - {preset: walker-walk, id: walker-walk-action, adversary: {kind: action, mode: noisy, alpha: 0.1}}
  - {preset: walker-walk, id: walker-walk-observation,
     adversary: {kind: observation, bound: 0.1, scale: std}}
  - {preset: hopper-hop, curriculum: {xi: 1}}
  - {preset: hopper-hop, id: hopper-hop-action, curriculum: {xi: 1},
     adversary: {kind: action, mode: noisy, alpha: 0.1}}
  - {preset: hopper-hop, id: hopper-hop-observation, curriculum: {xi: 1},
     adversary: {kind: observation, bound: 0.1, scale: std}}

curricula:
  qarl-default: {name: self-paced-gamma}

algorithms:
  # SAC has no adversary: one protagonist per task, evaluated against every kind like the others.
  - {name: sac, environments: [cheetah-run, walker-walk, hopper-hop]}
  - rarl
  - {name: qarl, label: qarl, curriculum: qarl-default}

evaluation:
  episodes: 20
  sweeps: false
  grid: false
  best_response: {steps: 50000}
  threats:
    - force
    - {kind: action, mode: noisy, alpha: 0.1}
    - {kind: observation, bound: 0.1, scale: std}

report: {reference: sac}

profiles:
  paper:
    seeds: 10
    evaluation: {episodes: 50, best_response: {steps: 100000}}

  # One task, 2 seeds, short training: the machinery and the matrix, not a ranking of the
  # algorithms (qarl-bench plan's estimate: under 20 minutes on 2 cores).
  quick:
    seeds: 2
    budget: {iterations: 12, episodes_per_phase: 2, horizon: 250, checkpoint_every: 2}
    environments:
      - cheetah-run
      - {preset: cheetah-run, id: cheetah-run-action, adversary: {kind: action, mode: noisy, alpha: 0.1}}
      - {preset: cheetah-run, id: cheetah-run-observation,
         adversary: {kind: observation, bound: 0.1, scale: std}}
    curricula:
      qarl-default: {name: self-paced-gamma, xi: 5}
    algorithms:
      - {name: sac, environments: [cheetah-run],
         params: {hidden: [256, 256], learning_starts: 500, actor_starts: 500}}
      - {name: rarl, params: {hidden: [256, 256], learning_starts: 500, actor_starts: 500}}
      - {name: qarl, label: qarl, curriculum: qarl-default,
         params: {hidden: [256, 256], learning_starts: 500, actor_starts: 500}}
    evaluation: {episodes: 3, best_response: {steps: 3000}}
    report: {interval_min_seeds: 2, band_min_seeds: 2}

  # Seconds: tiny networks and budgets; for tests.
  smoke:
    seeds: 1
    budget: {iterations: 1, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
    environments:
      - cheetah-run
      - {preset: cheetah-run, id: cheetah-run-action, adversary: {kind: action, mode: noisy, alpha: 0.1}}
      - {preset: cheetah-run, id: cheetah-run-observation,
         adversary: {kind: observation, bound: 0.1, scale: std}}
    algorithms:
      - {name: sac, environments: [cheetah-run],
         params: {hidden: [16, 16], batch_size: 8, learning_starts: 10, actor_starts: 10}}
      - {name: rarl, params: {hidden: [16, 16], batch_size: 8, learning_starts: 10, actor_starts: 10}}
    evaluation: {episodes: 1, curve_episodes: 1, best_response: {steps: 40}}
