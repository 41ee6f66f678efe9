# The QARL paper's dm_control study (Reddi et al., ICLR 2024): every task of the paper against the
# paper's adversaries, SAC, RARL, QARL, Force-Curriculum, MixedNE-LD and CAT, paper budgets.
#
#   qarl-bench run suites/mujoco.yaml --profile quick    # ~15 min on 2 cores, every figure
#   qarl-bench run suites/mujoco.yaml --profile smoke    # seconds (tests)
#   qarl-bench run suites/mujoco.yaml --profile paper    # the full study (weeks of CPU time)
#   qarl-bench run suites/mujoco.yaml --profile repro    # the paper's comparison on one task, ~80 min
name: mujoco
description: QARL paper study on the dm_control suite
seeds: 5
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}

# The performance threshold xi of every self-paced curriculum (QARL's teacher, Force-Curriculum's,
# the ablations') is stated once per task, on the environment; an algorithm's curriculum entry that
# sets xi itself overrides it. The paper: 10 by default (cheetah, walker, cartpole, ...), 1 on
# hopper. Quadruped: 10, the authors' value for every other task whose reward lies in [0, 1]: their
# 100 is out of reach here (a 500-step return discounted at 0.99 is at most 99.3), so the teacher
# would never move; it belongs to the navigation task, which pays up to 5 per step. Standing upright
# pays 0.5 per step on walk and run, so 10, like walker's 10, asks the protagonist to keep its feet.
environments:
  - cheetah-run
  - walker-walk
  - walker-run
  - {preset: hopper-hop, curriculum: {xi: 1}}
  - cartpole-balance
  - cartpole-balance_sparse
  - cartpole-swingup
  - cartpole-swingup_sparse
  - pendulum-swingup
  - acrobot-swingup
  - acrobot-swingup_sparse
  - reacher-easy
  - reacher-hard
  - ball_in_cup-catch
  - {preset: quadruped-walk, curriculum: {xi: 10}}
  - {preset: quadruped-run, curriculum: {xi: 10}}

curricula:
  qarl-default: {name: self-paced-gamma}  # xi: the environment's (default 10)

algorithms:
  - sac
  - rarl
  - {name: qarl, label: qarl, curriculum: qarl-default}
  - force-curriculum  # its self-paced teacher takes the same per-task xi
  - {name: mixedne-ld, params: {delta: 0.1}}
  - cat

evaluation:
  episodes: 20
  deterministic: true
  nominal: true
  adversary: true
  sweeps: true
  grid: true

report: {reference: sac}

profiles:
  # The authors' protocol where it differs from our defaults (docs/paper-protocol.md, row by row):
  # stochastic evaluation; masses written without recomputing MuJoCo's derived constants; two
  # masses each on acrobot and ball_in_cup; QARL's final adversary at temperature 0; RARL's
  # quadruped adversary of 64 units; Force-Curriculum's, MixedNE-LD's and CAT's released variants;
  # an adversary point for SAC (zero force), MixedNE-LD (its mixture) and CAT (a fresh attack); self-paced
  # teachers that keep updating past their target; scores relative to SAC's value of the same measure.
  paper:
    evaluation: {deterministic: false}
    curricula:
      qarl-default: {name: self-paced-gamma, after_target: continue}
    report: {normalise: same-measure}
    environments:
      - {preset: cheetah-run, robustness: {torso_mass: {recompute_constants: false}}}
      - {preset: walker-walk, robustness: {torso_mass: {recompute_constants: false}}}
      - {preset: walker-run, robustness: {torso_mass: {recompute_constants: false}}}
      - {preset: hopper-hop, curriculum: {xi: 1}, robustness: {torso_mass: {recompute_constants: false}}}
      - {preset: cartpole-balance, robustness: {pole_mass: {recompute_constants: false},
                                                cart_mass: {recompute_constants: false}}}
      - {preset: cartpole-balance_sparse, robustness: {pole_mass: {recompute_constants: false},
                                                       cart_mass: {recompute_constants: false}}}
      - {preset: cartpole-swingup, robustness: {pole_mass: {recompute_constants: false},
                                                cart_mass: {recompute_constants: false}}}
      - {preset: cartpole-swingup_sparse, robustness: {pole_mass: {recompute_constants: false},
                                                       cart_mass: {recompute_constants: false}}}
      - {preset: pendulum-swingup, robustness: {pole_mass: {recompute_constants: false},
                                                end_mass: {recompute_constants: false}}}
      - {preset: acrobot-swingup, robustness: &acrobot
           {arm_mass: null,
            upper_arm_mass: {kind: mass, body: upper_arm, inertia: false, range: [0.95, 1.05],
                             recompute_constants: false},
            lower_arm_mass: {kind: mass, body: lower_arm, inertia: false, range: [0.95, 1.05],
                             recompute_constants: false}}}
      - {preset: acrobot-swingup_sparse, robustness: *acrobot}
      - {preset: reacher-easy, robustness: &reacher {arm_mass: {recompute_constants: false},
                                                     hand_mass: {recompute_constants: false}}}
      - {preset: reacher-hard, robustness: *reacher}
      - {preset: ball_in_cup-catch, robustness:
           {ball_mass: {recompute_constants: false},
            cup_mass: {kind: mass, body: cup, inertia: false, range: [0.01, 0.11],
                       recompute_constants: false}}}
      - {preset: quadruped-walk, robustness: {torso_mass: {recompute_constants: false}}}
      - {preset: quadruped-run, robustness: {torso_mass: {recompute_constants: false}}}
    algorithms:
      - {name: sac, params: {vs_adversary: zero-force}}
      - {name: rarl,
         environments: [cheetah-run, walker-walk, walker-run, hopper-hop, cartpole-balance,
                        cartpole-balance_sparse, cartpole-swingup, cartpole-swingup_sparse,
                        pendulum-swingup, acrobot-swingup, acrobot-swingup_sparse, reacher-easy,
                        reacher-hard, ball_in_cup-catch]}
      - {name: rarl, params: {adversary_hidden: [64, 64, 64]},
         environments: [quadruped-walk, quadruped-run]}
      - {name: qarl, label: qarl, curriculum: qarl-default, params: {final_adversary_temperature: zero}}
      - {name: force-curriculum, label: force-curriculum,
         curriculum: {name: self-paced-gamma, after_target: continue},
         params: {stored_action: executed, budget_observation: force, curve_budget: curriculum-mean}}
      - {name: mixedne-ld, params: {delta: 0.1, adversary_bound: task, update_order: sequential,
                                    noise_schedule: compounded, vs_adversary: mixture}}
      - {name: cat, params: {stored_action: attacked, attack_variant: released, vs_adversary: attack}}

  # The paper's comparison at a size this 2-core machine runs in about 80 minutes (reports/mujoco-repro,
  # README "What the repro profile shows"): cartpole-balance, where SAC under the paper's settings rose
  # fastest of the candidate tasks (benchmarks/plateau.py), SAC, RARL and QARL with the paper's
  # hyperparameters and protocol (as the paper profile), 4 seeds, 12 iterations of 5 x 500 steps per
  # player. Far from the paper's 200 iterations: SAC has not reached its plateau at 30k steps.
  repro:
    seeds: 4
    budget: {iterations: 12, episodes_per_phase: 5, horizon: 500, checkpoint_every: 1}
    environments:
      - {preset: cartpole-balance, robustness: {pole_mass: {points: 7, recompute_constants: false},
                                                cart_mass: {points: 7, recompute_constants: false}}}
    algorithms:
      - sac
      - rarl
      - {name: qarl, label: qarl, curriculum: qarl-default, params: {final_adversary_temperature: zero}}
    evaluation: {episodes: 10, deterministic: false, best_response: {steps: 10000}}
    # 4 seeds: bootstrap intervals and bands from 4 on (coarse: a percentile bootstrap of 4 values)
    report: {normalise: same-measure, interval_min_seeds: 4, band_min_seeds: 4}

  # Every figure of the report in about 15 minutes on 2 cores: one task, 3 seeds, short training
  # with 2 x 256 networks that learn from 1000 transitions on. Far too short to rank the
  # algorithms: it shows the machinery and the figures, not the paper's result.
  quick:
    seeds: 3
    budget: {iterations: 8, episodes_per_phase: 2, horizon: 500, checkpoint_every: 2}
    environments:
      - preset: cartpole-swingup
        robustness: {pole_mass: {points: 5}, cart_mass: {points: 5}}
    curricula:
      qarl-default: {name: self-paced-gamma, xi: 5}
    algorithms:
      - {name: sac, params: {hidden: [256, 256], learning_starts: 1000, actor_starts: 1000}}
      - {name: rarl, params: {hidden: [256, 256], learning_starts: 1000, actor_starts: 1000}}
      - {name: qarl, label: qarl, curriculum: qarl-default,
         params: {hidden: [256, 256], learning_starts: 1000, actor_starts: 1000}}
      - {name: force-curriculum,
         params: {hidden: [256, 256], learning_starts: 1000, actor_starts: 1000}}
      - {name: mixedne-ld, params: {hidden: [256, 256], learning_starts: 1000}}
      - {name: cat, params: {hidden: [256, 256], learning_starts: 1000, actor_starts: 1000}}
    evaluation: {episodes: 3, best_response: {steps: 3000}}

  # Seconds: tiny networks and budgets; for tests and for checking an installation.
  smoke:
    seeds: 2
    budget: {iterations: 2, episodes_per_phase: 1, horizon: 30, checkpoint_every: 1}
    environments:
      - preset: cartpole-swingup
        robustness: {pole_mass: {points: 3}, cart_mass: {points: 3}}
    algorithms:
      - {name: sac, params: {hidden: [32, 32], batch_size: 16, learning_starts: 20, actor_starts: 20}}
      - {name: qarl, label: qarl, curriculum: qarl-default,
         params: {hidden: [32, 32], batch_size: 16, learning_starts: 20, actor_starts: 20}}
    evaluation: {episodes: 1, curve_episodes: 1, best_response: {steps: 60}}
