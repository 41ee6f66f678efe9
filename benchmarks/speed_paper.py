"""QARL at the paper's settings on dm_control cartpole-swingup: throughput and resident memory over time.

    python benchmarks/speed_paper.py paper [--quick] [k=8] [updates=50000] [buffer_size=5000]

The paper's settings are qarl-bench's QARL defaults: 3 x 256 ReLU networks, batch 256, one gradient step
every 3 env steps of the learning player, learning from 3,000 stored transitions (the actor from 5,000),
self-paced Gamma curriculum over the adversary's temperature; 5 episodes of 500 steps per phase, an
adversary phase then a protagonist phase per iteration (5,000 env steps, 1,666 gradient steps). The
authors' implementation, measured on this machine, trains at 89 env steps/s (58 s per iteration).

Memory: the replay buffers hold ``buffer_size`` transitions per player and seed (default 5,000, not
the paper's 10^6, so that they fill within the run: after iteration 1); the run goes on until
``updates`` gradient steps summed over the seeds (K x the per-seed count), at least 50,000, and at
least ``min_iterations`` (12) iterations. Resident memory (RSS), its high-water mark and glibc's heap
(in use, freed but kept) are read after every iteration; "flat" is judged on the second half of the
iterations after the buffers filled (the first few after filling still grow by some MiB while the
allocator's pools reach their working size).
Throughput: seed-steps per second (env steps summed over the K seeds) over the iterations from 2 on,
when both players learn every phase with full buffers.
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from speed_common import Clock, malloc_heap_mib, peak_rss_mib, rates, rss_mib, worker_main  # noqa: E402

TASK = "cartpole-swingup"
AUTHORS_STEPS_PER_S = 89.0
STEADY_FROM = 2  # the first iteration with both players learning all phase long on full buffers


def paper(quick: bool = False, k: int = 1, updates: int | None = None,
          buffer_size: int | None = None, max_iterations: int = 1000,
          overrides: dict | None = None, horizon: int | None = None,
          min_iterations: int | None = None) -> dict:
    from qarl_bench.api import AgentContext, Budget
    from qarl_bench.builtins.qarl import QARLParams
    from qarl_bench.builtins.qarl.agent import QARLAgent
    from qarl_bench.envs import load

    episodes, horizon = (1, horizon or 150) if quick else (5, horizon or 500)
    overrides = {**(dict(learning_starts=150, actor_starts=200) if quick else {}), **(overrides or {})}
    buffer_size = buffer_size or (300 if quick else 5000)
    # quick: one steady iteration; full: >= 50,000 seed-updates
    updates = updates or (0 if quick else 50_000)
    # and at least this many iterations, so that K = 8 (50,000 seed-updates in 5 iterations) runs
    # long enough after its buffers filled to tell a level from a slope
    min_iterations = min_iterations or (STEADY_FROM + 1 if quick else 12)
    params = QARLParams(buffer_size=buffer_size, **overrides)
    make = partial(load, TASK, horizon=horizon)
    probe = make()
    spec = probe.spec
    probe.close()
    ctx = AgentContext(spec=spec, make_env=make, seeds=list(range(k)),
                       budget=Budget(max_iterations, episodes, horizon))
    rss0 = rss_mib()
    agent = QARLAgent(params, ctx)  # builds its default curriculum, self-paced Gamma
    series = []
    steady = {"steps": 0, "updates": 0, "cpu": 0.0, "wall": 0.0}
    it = 0
    while it < max_iterations:
        before = agent.counters()[0]
        clock = Clock().start()
        agent.train_iteration(it)
        cpu, wall = clock.read()
        after = agent.counters()[0]
        steps, grads = after["env_steps"] - before["env_steps"], after["updates"] - before["updates"]
        series.append({"iteration": it, "updates": after["updates"] * k, "cpu_s": cpu,
                       "wall_s": wall, "rss_mib": rss_mib(), "peak_rss_mib": peak_rss_mib(),
                       "heap_mib": malloc_heap_mib(),
                       "seed_steps_per_s": k * steps / cpu})
        if it >= STEADY_FROM:
            steady["steps"] += k * steps
            steady["updates"] += k * grads
            steady["cpu"] += cpu
            steady["wall"] += wall
        it += 1
        if it > STEADY_FROM and it >= min_iterations and after["updates"] * k >= updates:
            break
    full = series[STEADY_FROM - 1]  # buffers full from here on
    last = series[-1]
    grew = (last["rss_mib"] - full["rss_mib"]) * 1024
    updates_after_full = last["updates"] - full["updates"]
    # the second half of the run after the buffers filled: a level or a slope? (the first
    # iterations after filling still grow while the allocator's pools reach their working size)
    mid = series[(STEADY_FROM - 1 + len(series) - 1) // 2]
    late = (last["rss_mib"] - mid["rss_mib"]) * 1024
    late_updates = last["updates"] - mid["updates"]
    return {
        "k": k, "task": TASK, "iterations": it, "buffer_size": buffer_size,
        "episodes_per_phase": episodes, "horizon": horizon, "overrides": overrides,
        "seed_updates": last["updates"],
        "steady_seed_steps_per_s": rates(steady["steps"], steady["cpu"], steady["wall"]),
        "steady_seed_updates_per_s": rates(steady["updates"], steady["cpu"], steady["wall"]),
        "vs_authors": rates(steady["steps"], steady["cpu"], steady["wall"])["cpu"]
        / AUTHORS_STEPS_PER_S,
        "rss_start_mib": rss0, "rss_full_mib": full["rss_mib"], "rss_end_mib": last["rss_mib"],
        "peak_rss_mib": last["peak_rss_mib"],
        "rss_growth_after_full_kib": grew,
        "rss_growth_kib_per_1000_updates": grew / max(updates_after_full, 1) * 1000,
        "updates_after_full": updates_after_full,
        "rss_mid_mib": mid["rss_mib"], "mid_iteration": mid["iteration"],
        "heap_full_mib": full["heap_mib"], "heap_end_mib": last["heap_mib"],
        "rss_late_growth_kib": late, "updates_late": late_updates,
        "rss_late_growth_kib_per_1000_updates": late / max(late_updates, 1) * 1000,
        "series": series,
    }


if __name__ == "__main__":
    worker_main({"paper": paper})
