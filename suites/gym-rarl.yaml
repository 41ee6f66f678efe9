# RARL's gymnasium MuJoCo tasks (Pinto et al., ICML 2017) with their adversaries (5 N per axis) and
# robustness tests (mass and friction scaled 0.5 - 1.5). One gymnasium step spans frame_skip physics
# steps, so these bounds are not comparable with the dm_control presets.
name: gym-rarl
seeds: 5
budget: {iterations: 200, episodes_per_phase: 5, horizon: 1000, checkpoint_every: 5}
environments:
  - gym-invertedpendulum-pole
  - gym-halfcheetah-torso
  - gym-halfcheetah-feet
  - gym-halfcheetah-torso-feet
  - gym-hopper-torso
  - gym-hopper-foot
  - gym-walker2d-torso
  - gym-walker2d-feet
  - gym-swimmer-torso
algorithms:
  - sac
  - rarl
  - {name: rarl, label: rarl-0.25, params: {train_force_scale: 0.25}}
  - {name: qarl, label: qarl, curriculum: {name: self-paced-gamma, xi: 10}}
evaluation: {episodes: 20, sweeps: true, grid: true}
report: {reference: sac}
profiles:
  paper: {}
  quick:
    seeds: 2
    budget: {iterations: 5, episodes_per_phase: 2, horizon: 500}
    environments: [gym-hopper-torso]
    evaluation: {episodes: 3}
