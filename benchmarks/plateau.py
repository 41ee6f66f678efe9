"""Where SAC plateaus soonest under the paper's settings, and what an iteration and an evaluation cost.

    python benchmarks/plateau.py curves [--tasks ...] [--seeds 0 1] [--iterations 10] [--jobs 2]
    python benchmarks/plateau.py timing --task cartpole-balance [--seeds 0 1 2 3]
    ... --json out.json                      # the raw curves / timings as well as the table

``curves``: SAC with the paper's settings (qarl_bench's SAC defaults: 3 x 256, actor lr 1e-4, critic
lr 3e-4, batch 256, learning from 3000 transitions, actor from 5000, one gradient step per 3 env
steps; 5 episodes of 500 steps per iteration) on each candidate task, the seeds of a task batched in
one process, at most ``--jobs`` processes at a time, one torch thread each. After every iteration
each seed plays ``--eval-episodes`` deterministic episodes with no adversary (the learning curve of
``qarl-bench run``, seeded the same way). The table gives, per task, the mean curve over seeds and
when it reached its plateau: the first iteration from which the seed-mean return stays at or above
90% of the best seed-mean return of the budget, and whether the last third of the budget still rose
(a curve that gains more than 5% of its best in its last third is "still rising": its plateau is
later than the budget, whatever the 90% iteration says).

``timing``: wall seconds per training iteration of sac, rarl, qarl (self-paced Gamma) and
force-curriculum at the paper's settings, K seeds in one process (as ``qarl-bench run`` batches
them), with learning switched on from the first transition so every timed iteration does its full
share of updates; then the evaluation's cost per episode (no adversary / against the trained
adversary) and of best-response training per 1000 env steps. The sizing of a run follows from these.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

TASKS = ("cartpole-swingup", "cartpole-balance", "pendulum-swingup", "reacher-easy")
ALGORITHMS = ("sac", "rarl", "qarl", "force-curriculum")
HERE = Path(__file__).resolve()


def _agent(name: str, task: str, seeds, iterations: int, episodes: int, horizon: int,
           overrides: dict | None = None):
    import torch

    from qarl_bench.api import AgentContext, Budget
    from qarl_bench.envs import load
    from qarl_bench.registry import build_registry

    torch.set_num_threads(1)
    component = build_registry().get("algorithm", name)
    params = component.params(**(overrides or {}), precision="fp32", device="cpu")
    make = partial(load, task, horizon=horizon)
    probe = make()
    spec = probe.spec
    probe.close()
    ctx = AgentContext(spec=spec, make_env=make, seeds=list(seeds), device="cpu",
                       budget=Budget(iterations, episodes, horizon))
    return component.build(params, ctx), make


def _curve_seeds(k: int, n: int, iteration: int) -> np.ndarray:
    from qarl_bench.run.evaluation import episode_seeds
    from qarl_bench.suite.schema import EvaluationConfig

    return np.tile(episode_seeds(EvaluationConfig(), "curve", iteration, n), (k, 1))


# --- curves --------------------------------------------------------------------------------------
def one_task(args) -> None:
    """Child process: train SAC on one task, print one JSON line per iteration."""
    from qarl_bench.run.rollout import run_episodes

    agent, make = _agent("sac", args.task, args.seeds, args.iterations, 5, 500)
    envs = [make() for _ in args.seeds]
    start, cpu0 = time.perf_counter(), time.process_time()
    for it in range(args.iterations):
        agent.train_iteration(it)
        returns = run_episodes(envs, agent.protagonist(), None,
                               _curve_seeds(len(args.seeds), args.eval_episodes, it), True).mean(1)
        print(json.dumps({"task": args.task, "iteration": it,
                          "env_steps": agent.counters()[0]["env_steps"],
                          "returns": [float(r) for r in returns],
                          "wall_s": time.perf_counter() - start,
                          "cpu_s": time.process_time() - cpu0}), flush=True)


def plateau(mean: np.ndarray) -> tuple[int, bool]:
    """(first iteration from which mean stays >= 90% of its best, whether the last third still rose)."""
    best = float(mean.max())
    if best <= 0:
        return len(mean) - 1, True
    above = mean >= 0.9 * best
    first = len(mean) - 1
    for i in range(len(mean) - 1, -1, -1):
        if not above[i]:
            break
        first = i
    third = max(1, len(mean) // 3)
    rising = float(mean[-1] - mean[-third - 1]) > 0.05 * best
    return first, rising


def run_curves(args) -> None:
    pending = list(args.tasks)
    running: list[tuple[str, subprocess.Popen]] = []
    rows: dict[str, list[dict]] = {t: [] for t in args.tasks}
    while pending or running:
        while pending and len(running) < args.jobs:
            task = pending.pop(0)
            cmd = [sys.executable, str(HERE), "_task", "--task", task, "--iterations",
                   str(args.iterations), "--eval-episodes", str(args.eval_episodes), "--seeds",
                   *map(str, args.seeds)]
            running.append((task, subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)))
        task, proc = running.pop(0)
        assert proc.stdout is not None
        for line in proc.stdout:
            row = json.loads(line)
            rows[task].append(row)
            print(f"{task:<18} it {row['iteration']:>3} steps {row['env_steps']:>6} "
                  + " ".join(f"{r:6.1f}" for r in row["returns"])
                  + f"  wall {row['wall_s']:6.0f} s", flush=True)
        if proc.wait() != 0:
            raise SystemExit(f"{task}: child failed with {proc.returncode}")
    print(f"\nSAC, paper settings, seeds {args.seeds}, {args.iterations} iterations of 2500 env steps, "
          f"{args.eval_episodes} deterministic episodes per point\n")
    head = ("task", "return by iteration (seed mean)", "best", "plateau it (steps)", "last third",
            "s/iteration", "CPU s")
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    summary = {}
    for task in args.tasks:
        curve = np.array([r["returns"] for r in rows[task]])  # (iterations, seeds)
        mean = curve.mean(1)
        first, rising = plateau(mean)
        steps = rows[task][first]["env_steps"]
        per_it = rows[task][-1]["wall_s"] / len(rows[task])
        cpu = rows[task][-1]["cpu_s"]
        summary[task] = {"mean": mean.tolist(), "per_seed": curve.T.tolist(), "plateau_iteration": first,
                         "plateau_env_steps": steps, "still_rising": rising, "wall_s_per_iteration": per_it,
                         "cpu_s": cpu}
        print(f"| {task} | {' '.join(f'{m:.0f}' for m in mean)} | {mean.max():.0f} | "
              f"{first + 1} ({steps // 1000}k) | {'still rising' if rising else 'flat'} | "
              f"{per_it:.0f} | {cpu:.0f} |")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), "rows": rows, "summary": summary},
                                              indent=1))


# --- timing --------------------------------------------------------------------------------------
def run_timing(args) -> None:
    from qarl_bench.run.best_response import train_best_response
    from qarl_bench.run.rollout import run_episodes
    from qarl_bench.suite.schema import BestResponseConfig

    k = len(args.seeds)
    out: dict = {"task": args.task, "seeds": k, "training": {}, "evaluation": {}}
    eval_agent = None
    for name in args.algorithms:
        # learning from the first transition: every timed iteration does its full share of updates
        agent, make = _agent(name, args.task, args.seeds, 200, 5, 500,
                             {"learning_starts": 1, "actor_starts": 1})
        times, cpus = [], []
        for it in range(args.iterations):
            t0, c0 = time.perf_counter(), time.process_time()
            agent.train_iteration(it)
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        out["training"][name] = {"wall_s": times, "cpu_s": cpus}
        print(f"{name:<17} K={k}: per iteration, wall s {' '.join(f'{t:.1f}' for t in times)}; "
              f"CPU s {' '.join(f'{t:.1f}' for t in cpus)}", flush=True)
        if agent.adversary() is not None:
            eval_agent = (agent, make)
    if eval_agent is None:
        return
    agent, make = eval_agent
    envs = [make() for _ in range(k)]
    seeds = np.tile(np.arange(args.eval_episodes), (k, 1))
    for label, opponent in (("no adversary", None), ("vs adversary", agent.adversary())):
        t0, c0 = time.perf_counter(), time.process_time()
        run_episodes(envs, agent.protagonist(), opponent, seeds, True)
        wall, cpu = ((time.perf_counter() - t0) / args.eval_episodes,
                     (time.process_time() - c0) / args.eval_episodes)
        out["evaluation"][label] = {"wall_s": wall, "cpu_s": cpu}
        print(f"evaluation {label}: per episode of the K={k} seeds, wall {wall:.2f} s, CPU {cpu:.2f} s",
              flush=True)
    t0, c0 = time.perf_counter(), time.process_time()
    train_best_response(agent, make, BestResponseConfig(steps=args.br_steps), seeds=args.seeds)
    wall, cpu = ((time.perf_counter() - t0) / args.br_steps * 1000,
                 (time.process_time() - c0) / args.br_steps * 1000)
    out["evaluation"]["best response training per 1000 steps"] = {"wall_s": wall, "cpu_s": cpu}
    print(f"best-response training: per 1000 env steps of the K={k} seeds, wall {wall:.2f} s, "
          f"CPU {cpu:.2f} s", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=["curves", "timing", "_task"])
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--task", default="cartpole-balance")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--iterations", type=int, default=None,
                        help="curves: SAC iterations (default 10); timing: iterations per algorithm (2)")
    parser.add_argument("--eval-episodes", type=int, default=None,
                        help="curves: episodes per point (default 2); timing: episodes timed (default 4)")
    parser.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS))
    parser.add_argument("--br-steps", type=int, default=3000, help="timing: best-response env steps")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    timing = args.what == "timing"
    args.iterations = args.iterations or (2 if timing else 10)
    args.eval_episodes = args.eval_episodes or (4 if timing else 2)
    {"curves": run_curves, "timing": run_timing, "_task": one_task}[args.what](args)


if __name__ == "__main__":
    main()
