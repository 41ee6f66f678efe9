"""Resident memory and checkpoint size of one trial group at the paper's replay size, without training.

    python benchmarks/memory_group.py TASK ALGORITHM K [--suite suites/mujoco.yaml] [--profile NAME]

Builds the group's agent exactly as a worker does (``worker.build_agent``) for K seeds of one
configuration of the suite, then fills every replay buffer to its capacity (at the paper's budget,
200 iterations x 5 episodes x 500 steps = 500,000 transitions per player and seed) so that every page
of it is resident, as after half of a paper trial. Then it writes a checkpoint as the worker does
(``agent.state_dict()`` then ``torch.save``) and loads it back as a resumed worker does. Prints one
JSON line: RSS after the build, with full buffers, the high-water mark through the checkpoint and the
resume, the checkpoint's size, and the ray executor's estimate for the same group
(``ray_executor.group_memory``), which these figures calibrate (docs/cluster.md).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("task")
    p.add_argument("algorithm", help="an algorithm label of the suite, e.g. qarl")
    p.add_argument("k", type=int)
    p.add_argument("--suite", default=str(Path(__file__).resolve().parent.parent / "suites" / "mujoco.yaml"))
    p.add_argument("--profile", default=None,
                   help="a profile of the suite (default none: mujoco.yaml's budget is the paper's)")
    args = p.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "disable")
    import torch

    from qarl_bench.registry import build_registry
    from qarl_bench.run.ray_executor import group_memory
    from qarl_bench.run.worker import GroupJob, build_agent
    from qarl_bench.suite.resolve import resolve_file

    torch.set_num_threads(1)
    registry = build_registry()
    plan = resolve_file(args.suite, args.profile, registry)
    trials = [t for t in plan.trials if t.env_id == args.task and t.algorithm_label == args.algorithm]
    if len(trials) < args.k:
        raise SystemExit(f"{args.task} x {args.algorithm}: {len(trials)} trials, fewer than K={args.k}")
    trials = trials[: args.k]
    rss0 = rss_mib()
    t0 = time.perf_counter()
    agent, _, _ = build_agent(trials, registry=registry)
    built = rss_mib()
    replay = 0
    for player in (agent.protagonist_player, agent.adversary_player):
        if player is None:
            continue
        buffer = player.buffer
        buffer.data.fill_(0.5)
        buffer.size, buffer.pos = buffer.capacity, 0
        replay += buffer.data.numel() * buffer.data.element_size()
    full = rss_mib()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint.pt"
        torch.save(agent.state_dict(), path)
        checkpoint = path.stat().st_size
        after_save = rss_mib()
        agent.load_state_dict(torch.load(path, map_location="cpu", weights_only=False))
    result = {
        "task": args.task, "algorithm": args.algorithm, "k": args.k,
        "capacity_per_player_seed": agent.protagonist_player.buffer.capacity,
        "rss_imports_mib": round(rss0, 1), "rss_built_mib": round(built, 1),
        "rss_full_buffers_mib": round(full, 1), "rss_after_checkpoint_mib": round(after_save, 1),
        "peak_rss_mib": round(peak_mib(), 1), "replay_mib": round(replay / 2**20, 1),
        "checkpoint_mib": round(checkpoint / 2**20, 1),
        "estimate_mib": round(group_memory(GroupJob(trials, Path("."), registry=registry)) / 2**20, 1),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(result), flush=True)
    return result


if __name__ == "__main__":
    main()
