"""Learning quality of the baselines Force-Curriculum, MixedNE-LD and CAT on dm_control cartpole-swingup
with the paper's adversary (pole_1 pushed in x and z, 2.0 N per axis).

    python benchmarks/baselines.py --iterations 200                      # the paper's budget (hours)
    python benchmarks/baselines.py --iterations 20 --seeds 0 1 2
    python benchmarks/baselines.py --algorithms sac rarl cat --iterations 50   # any registered ones
    python benchmarks/baselines.py --quick                               # a smoke-sized run (~1 min)

Each algorithm is built from the registry with its own defaults (the paper's settings; ``--quick``
shrinks the networks and warm-up), takes its default curriculum as the runner would, and trains
``--iterations`` iterations of ``--episodes`` episodes per phase with all seeds batched in one
process. Printed per iteration: the training return and the algorithm's own schedule (force budget,
curriculum mean, attack radius, SGLD learning rate). At the end, per seed, the mean undiscounted
return of ``--eval-episodes`` deterministic episodes: nominal (no force), against the algorithm's
own final adversary at the whole bound (where it has one: Force-Curriculum, RARL, QARL) and against
uniform random forces at the whole bound (every algorithm; RARL's random-adversary test).
"""

from __future__ import annotations

import argparse
import os
import time
from functools import partial

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from qarl_bench.api import AgentContext, Budget, CurriculumContext  # noqa: E402
from qarl_bench.envs import load  # noqa: E402
from qarl_bench.registry import build_registry  # noqa: E402
from qarl_bench.run.rollout import run_episodes  # noqa: E402

TASK = "cartpole-swingup"
BASELINES = ("force-curriculum", "mixedne-ld", "cat")
QUICK = dict(hidden=(32, 32), batch_size=64, learning_starts=200, actor_starts=200)
SCHEDULE_KEYS = ("force/budget", "curriculum/mean", "attack/radius", "sgld/lr")


class UniformForce:
    """Uniform random forces at the whole bound, one stream per seed."""

    def __init__(self, k: int, dim: int, seed: int = 7):
        self.rngs = [np.random.default_rng([seed, i]) for i in range(k)]
        self.dim = dim

    def act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        return np.stack([rng.uniform(-1.0, 1.0, self.dim) for rng in self.rngs])


def build(name: str, args, spec, make_env):
    registry = build_registry()
    component = registry.get("algorithm", name)
    fields = component.params.model_fields
    settings = {k: v for k, v in QUICK.items() if k in fields} if args.quick else {}
    params = component.params(**settings)
    caps = component.capabilities
    curriculum = None
    if caps.uses_curriculum and caps.default_curriculum:
        teacher = registry.get("curriculum", caps.default_curriculum)
        cctx = CurriculumContext(args.iterations, args.episodes, spec.gamma, args.horizon)
        curriculum = partial(teacher.build, teacher.params(), cctx)
    seeds = args.seeds if caps.seed_batching else args.seeds[:1]
    ctx = AgentContext(spec=spec, make_env=make_env, seeds=seeds, device=args.device,
                       budget=Budget(args.iterations, args.episodes, args.horizon),
                       curriculum=curriculum)
    return component.build(params, ctx), seeds, settings


def evaluate(agent, seeds, make_env, spec, episodes: int) -> dict[str, np.ndarray]:
    k = len(seeds)
    envs = [make_env() for _ in seeds]
    episode_seeds = np.tile(np.random.default_rng(2024).integers(0, 2**31, episodes), (k, 1))
    protagonist = agent.protagonist()
    out = {"nominal": run_episodes(envs, protagonist, None, episode_seeds).mean(axis=1)}
    own = agent.adversary()
    out["own adversary"] = (run_episodes(envs, protagonist, own, episode_seeds).mean(axis=1)
                            if own is not None else np.full(k, np.nan))
    random_force = UniformForce(k, spec.adversary_action_dim)
    out["random force"] = run_episodes(envs, protagonist, random_force, episode_seeds).mean(axis=1)
    for env in envs:
        env.close()
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algorithms", nargs="+", default=list(BASELINES))
    parser.add_argument("--iterations", type=int, help="default 200 (--quick: 3)")
    parser.add_argument("--episodes", type=int, help="episodes per phase, default 5 (--quick: 1)")
    parser.add_argument("--horizon", type=int, help="default 500 (--quick: 200)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--eval-episodes", type=int, help="default 10 (--quick: 2)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--quick", action="store_true",
                        help="small networks and warm-up; by default 3 iterations of 1 episode of 200 steps")
    args = parser.parse_args(argv)
    defaults = dict(iterations=3, episodes=1, horizon=200, eval_episodes=2) if args.quick else dict(
        iterations=200, episodes=5, horizon=500, eval_episodes=10)
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    torch.set_num_threads(args.threads)
    make_env = partial(load, TASK, horizon=args.horizon)
    probe = make_env()
    spec = probe.spec
    probe.close()

    finals = []
    for name in args.algorithms:
        agent, seeds, settings = build(name, args, spec, make_env)
        print(f"\n{name} on {TASK}: seeds {seeds}, {args.iterations} iterations x {args.episodes} "
              f"episodes x {args.horizon} steps per phase; overrides {settings or 'none'}")
        start = time.perf_counter()
        for it in range(args.iterations):
            records = agent.train_iteration(it)
            counters = agent.counters()[0]
            schedule = "  ".join(f"{key} {records[0][key]:.4g}" for key in SCHEDULE_KEYS
                                 if key in records[0])
            returns = "  ".join(f"{r['train/return']:7.1f}" for r in records)
            print(f"  iteration {it + 1:>4}  env steps {counters['env_steps']:>8}  updates "
                  f"{counters['updates']:>7}  train return {returns}  {schedule}  "
                  f"[{time.perf_counter() - start:.0f} s]", flush=True)
        result = evaluate(agent, seeds, make_env, spec, args.eval_episodes)
        for i, seed in enumerate(seeds):
            finals.append((name, seed, *(result[key][i] for key in result)))

    print(f"\nfinal returns on {TASK} ({args.eval_episodes} deterministic episodes of "
          f"{args.horizon} steps; forces at the whole bound)")
    print(f"{'algorithm':<18}{'seed':>5}{'nominal':>10}{'own adversary':>15}{'random force':>14}")
    for name, seed, nominal, own, rand in finals:
        print(f"{name:<18}{seed:>5}{nominal:>10.1f}{own:>15.1f}{rand:>14.1f}")


if __name__ == "__main__":
    main()
