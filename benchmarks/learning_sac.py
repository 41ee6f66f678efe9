"""Learning quality of the batched SAC, and of RARL and QARL, on dm_control cartpole-swingup.

    python benchmarks/learning_sac.py sac [--steps 60000] [--seeds 0 1]     # ~20+ min on one core
    python benchmarks/learning_sac.py sac --update fused [--device cuda] [--json out.json]
    python benchmarks/learning_sac.py qarl --iterations 20 [--seeds 0 1]    # the paper's settings
    python benchmarks/learning_sac.py rarl --iterations 20
    python benchmarks/learning_sac.py updates [--k 1 4] [--seconds 4]       # gradient steps per s
    ... --quick                                                            # a smoke-sized run

``sac``: no adversary, settings comparable to Stable-Baselines3's defaults (2 x 256 ReLU, Adam 3e-4
everywhere, batch 256, one gradient step per env step, 1000 uniform-random warm-up steps, initial
temperature 1.0 as SB3's 'auto', target entropy -dim(A)), dm_control's own 1000-step episodes. The
seeds train together in one batched process (K = len(seeds)); every ``--eval-every`` env steps each
is evaluated deterministically over 5 episodes. SB3's SAC reaches ~800 on this task by 60k steps;
the target here is a mean >= 700 at 60k.

``qarl`` / ``rarl``: the paper's algorithm settings (SAC defaults of qarl_bench, 5 episodes of 500
steps per phase) against the preset's adversary, printing per iteration the training return, the
learning-curve returns (2 deterministic episodes with zero force and against the current adversary)
and, for QARL, the curriculum (Gamma shape k and mean temperature).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from functools import partial
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from qarl_bench.api import AgentContext, Budget  # noqa: E402
from qarl_bench.envs import load  # noqa: E402
from qarl_bench.run.rollout import run_episodes  # noqa: E402

TASK = "cartpole-swingup"
SB3_LIKE = dict(hidden=(256, 256), actor_lr=3e-4, critic_lr=3e-4, temperature_lr=3e-4,
                batch_size=256, update_every=1, learning_starts=1000, actor_starts=1000,
                initial_temperature=1.0, warmup_actions="uniform")
QUICK = dict(hidden=(32, 32), batch_size=64, learning_starts=200, actor_starts=200)


def _context(seeds, iterations, episodes, horizon, device, curriculum=None) -> AgentContext:
    make = partial(load, TASK, horizon=horizon)
    probe = make()
    spec = probe.spec
    probe.close()
    return AgentContext(spec=spec, make_env=make, seeds=list(seeds), device=device,
                        budget=Budget(iterations, episodes, horizon), curriculum=curriculum)


def _eval_seeds(k: int, n: int, point: int) -> np.ndarray:
    return np.tile(np.random.default_rng([2024, point]).integers(0, 2**31, n), (k, 1))


def run_sac(args) -> None:
    from qarl_bench.builtins.sac import SACAlgorithmParams
    from qarl_bench.builtins.sac.agent import SACAgent

    settings = {**SB3_LIKE, **(QUICK if args.quick else {}), "precision": args.precision,
                "update": args.update}
    params = SACAlgorithmParams(**settings)
    episodes = max(1, args.eval_every // args.horizon)
    iterations = max(1, args.steps // (episodes * args.horizon))
    ctx = _context(args.seeds, iterations, episodes, args.horizon, args.device)
    agent = SACAgent(params, ctx)
    eval_envs = [ctx.make_env() for _ in args.seeds]
    print(f"SAC on {TASK}: seeds {args.seeds} batched (K={len(args.seeds)}), "
          f"{iterations} x {episodes * args.horizon} env steps, horizon {args.horizon}, "
          f"torch threads {torch.get_num_threads()}; settings {settings}")
    start = time.perf_counter()
    returns = None
    for it in range(iterations):
        agent.train_iteration(it)
        returns = run_episodes(eval_envs, agent.protagonist(), None,
                               _eval_seeds(len(args.seeds), 5, it), deterministic=True).mean(1)
        counters = agent.counters()[0]
        wall = time.perf_counter() - start
        print(f"env steps {counters['env_steps']:>7}  updates {counters['updates']:>7}  "
              + "  ".join(f"seed {s}: {r:7.1f}" for s, r in zip(args.seeds, returns, strict=True))
              + f"  mean {returns.mean():7.1f}  wall {wall:6.0f} s  "
              f"({counters['updates'] * len(args.seeds) / wall:.0f} seed-updates/s)", flush=True)
    steps = agent.counters()[0]["env_steps"]
    print(f"return at {steps} env steps (deterministic, 5 episodes): "
          + ", ".join(f"seed {s} {r:.1f}" for s, r in zip(args.seeds, returns, strict=True))
          + f"; mean {returns.mean():.1f} (target >= 700 at 60000)")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "task": TASK, "algorithm": "sac", "seeds": args.seeds, "env_steps": steps,
            "device": args.device, "update": args.update, "precision": args.precision,
            "returns": [float(r) for r in returns], "mean": float(returns.mean()),
            "target": 700.0, "met": bool(returns.mean() >= 700.0) if steps >= 60_000 else None,
            "wall_s": time.perf_counter() - start}, indent=1))


def run_adversarial(args) -> None:
    if args.algorithm == "qarl":
        from qarl_bench.builtins.qarl import QARLParams as Params
        from qarl_bench.builtins.qarl.agent import QARLAgent as Agent
    else:
        from qarl_bench.builtins.rarl import RARLParams as Params
        from qarl_bench.builtins.rarl.agent import RARLAgent as Agent
    settings = {**(QUICK if args.quick else {}), "precision": args.precision, "update": args.update}
    params = Params(**settings)
    ctx = _context(args.seeds, args.iterations, args.episodes, args.horizon, args.device)
    agent = Agent(params, ctx)  # QARL builds its default curriculum, self-paced-gamma
    eval_envs = [ctx.make_env() for _ in args.seeds]
    print(f"{args.algorithm.upper()} on {TASK} (adversary {ctx.spec.adversary_axes}): seeds "
          f"{args.seeds}, {args.iterations} iterations x 2 phases x {args.episodes} episodes x "
          f"{args.horizon} steps; settings {params.model_dump(exclude_defaults=True)}")
    start = time.perf_counter()
    for it in range(args.iterations):
        rows = agent.train_iteration(it)
        seeds = _eval_seeds(len(args.seeds), 2, it)
        nominal = run_episodes(eval_envs, agent.protagonist(), None, seeds).mean(1)
        against = run_episodes(eval_envs, agent.protagonist(), agent.curve_adversary(),
                               seeds).mean(1)
        parts = []
        for s, row, n, a in zip(args.seeds, rows, nominal, against, strict=True):
            text = f"seed {s}: train {row['train/return']:6.1f} nominal {n:6.1f} adv {a:6.1f}"
            if "curriculum/shape" in row:
                text += (f" k {row['curriculum/shape']:5.2f} mean-alpha "
                         f"{row['curriculum/mean']:.4f}")
            parts.append(text)
        print(f"it {it:>3} steps {agent.counters()[0]['env_steps']:>7} "
              f"wall {time.perf_counter() - start:6.0f} s | " + " | ".join(parts), flush=True)


def run_updates(args) -> None:
    from qarl_bench.sac.learner import SAC, SACParams

    torch.set_num_threads(1)
    for hidden in ((256, 256, 256), (256, 256)):
        for k in args.k:
            player = SAC(SACParams(hidden=hidden), obs_dim=6, act_dim=1, seeds=list(range(k)),
                         role="protagonist", gamma=0.99, capacity=10_000, device=args.device)
            player.buffer.data.normal_()
            player.buffer.size = 10_000
            for _ in range(5):
                player.update()
            n, t0, c0 = 0, time.perf_counter(), time.process_time()
            while time.perf_counter() - t0 < args.seconds:
                player.update()
                n += 1
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            print(f"hidden {hidden}, batch 256, K={k}: {n / wall:6.1f} updates/s wall "
                  f"({n / cpu:6.1f} per CPU second), {n * k / wall:6.1f} seed-updates/s")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("algorithm", choices=["sac", "qarl", "rarl", "updates"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--steps", type=int, default=60_000, help="sac: env steps per seed")
    parser.add_argument("--eval-every", type=int, default=10_000, help="sac: env steps")
    parser.add_argument("--iterations", type=int, default=20, help="qarl/rarl iterations")
    parser.add_argument("--episodes", type=int, default=5, help="qarl/rarl: episodes per phase")
    parser.add_argument("--horizon", type=int, default=None,
                        help="episode length (default: 1000 for sac, 500 for qarl/rarl)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                        help="sac/qarl/rarl: bf16 autocast in the updates (the learning check for bf16)")
    parser.add_argument("--update", choices=["eager", "fused"], default="eager",
                        help="sac/qarl/rarl: the gradient step's path (fused: the learning check "
                        "of update: fused, a CUDA graph on cuda)")
    parser.add_argument("--json", default=None, help="sac: write the final returns here")
    parser.add_argument("--k", type=int, nargs="+", default=[1, 4], help="updates: batch sizes")
    parser.add_argument("--seconds", type=float, default=4.0, help="updates: time per figure")
    parser.add_argument("--quick", action="store_true",
                        help="small nets and early learning: shows the script works, not quality")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.horizon is None:
        args.horizon = 1000 if args.algorithm == "sac" else 500
    {"sac": run_sac, "qarl": run_adversarial, "rarl": run_adversarial,
     "updates": run_updates}[args.algorithm](args)


if __name__ == "__main__":
    main()
