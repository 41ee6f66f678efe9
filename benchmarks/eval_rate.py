"""Evaluation env steps per CPU-second of one process: a QARL group's protagonist on cheetah-run.

    python benchmarks/eval_rate.py

Builds the group as a worker does (``worker.build_agent``, the paper's budget), then plays 2 episodes
of 500 steps per seed with ``run_episodes``, nominal and against the adversary, for K=1 and K=8
seeds, and prints the rate per CPU-second of this process (docs/cluster.md extrapolates the study's
evaluation cost from it). The networks are untrained: the cost of a step does not depend on them.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

SUITE = """
name: eval-rate
seeds: 8
budget: {iterations: 200, episodes_per_phase: 5, horizon: 500, checkpoint_every: 5}
environments: [cheetah-run]
algorithms: [qarl]
"""


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "disable")
    import numpy as np
    import torch

    from qarl_bench.registry import build_registry
    from qarl_bench.run.rollout import run_episodes
    from qarl_bench.run.worker import build_agent
    from qarl_bench.suite.resolve import resolve_file

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "suite.yaml"
        path.write_text(SUITE)
        plan = resolve_file(path)
    registry = build_registry()
    for k in (1, 8):
        agent, make_env, _ = build_agent(plan.trials[:k], registry=registry)
        envs = [make_env() for _ in range(k)]
        seeds = np.arange(2 * k).reshape(k, 2)
        run_episodes(envs, agent.protagonist(), None, seeds[:, :1])  # warm up
        cpu = time.process_time()
        run_episodes(envs, agent.protagonist(), None, seeds)
        run_episodes(envs, agent.protagonist(), agent.curve_adversary(), seeds)
        cpu = time.process_time() - cpu
        steps = 2 * k * 2 * 500
        print(f"K={k}: {steps} evaluation env steps in {cpu:.1f} CPU s: {steps / cpu:.0f} per CPU-second")


if __name__ == "__main__":
    main()
