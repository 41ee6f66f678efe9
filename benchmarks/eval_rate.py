"""Evaluation env steps per CPU-second of one process: a QARL group's protagonist on cheetah-run,
today's evaluation loop and the batched one (``evaluation.batch_width``) side by side.

    python benchmarks/eval_rate.py                       # K = 1 and 8; widths 8 and 20
    python benchmarks/eval_rate.py rate ks='[8]' widths='[20]' deterministic=false
    python benchmarks/eval_rate.py rate --quick          # a few seconds' smoke

Builds the group as a worker does (``worker.build_agent``, the paper's budget), then plays episodes
of 500 steps per seed, nominal and against the adversary: with ``run_episodes`` (one episode per
seed at a time, 2 per seed) and with ``run_episodes_batched`` at each width W (W episodes per seed,
every slot busy). The paths alternate in ``rounds`` rounds after one warm-up episode each, and the
rate is per CPU-second of this process (docs/cluster.md extrapolates the study's evaluation cost
from it). The networks are untrained: the cost of a step does not depend on them. The last line is
``RESULT {json}`` (``benchmarks/run.py`` reads it).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from speed_common import Clock, rates, worker_main  # noqa: E402

SUITE = """
name: eval-rate
seeds: 8
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}
environments: [cheetah-run]
algorithms: [qarl]
"""


def measure_rate(quick: bool = False, ks=(1, 8), widths=(8, 20), episodes: int = 2,
                 deterministic: bool = True, rounds: int = 2) -> dict:
    from qarl_bench.suite.resolve import resolve_file

    suite = SUITE if not quick else SUITE.replace("horizon: 500", "horizon: 50")
    if quick:
        ks, widths, rounds = [k for k in ks if k <= 2] or [1], [min(widths)], 1
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "suite.yaml"
        path.write_text(suite)
        plan = resolve_file(path)
    horizon = plan.trials[0].horizon
    out: dict = {"horizon": horizon, "deterministic": deterministic, "rounds": rounds, "by_k": {}}
    for k in ks:
        out["by_k"][str(k)] = _measure_k(plan.trials[:k], horizon, widths, episodes, deterministic,
                                         rounds)
    return out


def _measure_k(trials, horizon: int, widths, episodes: int, deterministic: bool, rounds: int) -> dict:
    import numpy as np

    from qarl_bench.registry import build_registry
    from qarl_bench.run.rollout import run_episodes, run_episodes_batched
    from qarl_bench.run.worker import build_agent

    k = len(trials)
    agent, make_env, _ = build_agent(trials, registry=build_registry())
    protagonist, adversary = agent.protagonist(), agent.curve_adversary()
    envs = [make_env() for _ in range(k)]
    rows = {w: [[make_env() for _ in range(w)] for _ in range(k)] for w in widths}

    def today(seeds, _w):
        run_episodes(envs, protagonist, None, seeds, deterministic)
        run_episodes(envs, protagonist, adversary, seeds, deterministic)

    def batched(seeds, w):
        run_episodes_batched(rows[w], protagonist, None, seeds, w, deterministic)
        run_episodes_batched(rows[w], protagonist, adversary, seeds, w, deterministic)

    # name -> (play, width argument, episodes per seed of one round)
    paths = {"today": (today, None, episodes), **{f"W={w}": (batched, w, w) for w in widths}}
    cpu = dict.fromkeys(paths, 0.0)
    wall = dict.fromkeys(paths, 0.0)
    steps = dict.fromkeys(paths, 0)
    for play, w, _ in paths.values():  # warm-up: one episode per seed
        play(np.arange(k).reshape(k, 1) + 10_000, w)
    for r in range(rounds):
        for name, (play, w, n) in paths.items():
            seeds = np.arange(k * n).reshape(k, n) + r * 1000
            clock = Clock().start()
            play(seeds, w)
            c, t = clock.read()
            cpu[name] += c
            wall[name] += t
            steps[name] += 2 * k * n * horizon
    figures = {name: {"env_steps": steps[name], "cpu_s": cpu[name],
                      **rates(steps[name], cpu[name], wall[name])} for name in paths}
    for name, f in figures.items():
        f["x_today"] = f["cpu"] / figures["today"]["cpu"]
        print(f"K={k} {name:<6}: {f['env_steps']} evaluation env steps in {f['cpu_s']:.1f} CPU s: "
              f"{f['cpu']:.0f} per CPU-second ({f['x_today']:.2f} x today)", flush=True)
    for env in [*envs, *(e for row in rows.values() for r in row for e in r)]:
        env.close()
    return figures


if __name__ == "__main__":
    argv = sys.argv[1:]
    if not argv or argv[0] != "rate":
        argv = ["rate", *argv]
    worker_main({"rate": measure_rate}, argv)
