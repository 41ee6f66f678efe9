"""What the study costs on this host, from ``plan``'s estimator: the table of docs/cluster.md.

    python benchmarks/study_cost.py [suites/mujoco.yaml] [--profile paper] [--json out.json]

Calibrates this host (or reads its cached calibration, as ``plan`` does), then prints, for the
suite's plan: the CPU-hours of training and of evaluation, the dearest and the mean group, and the
wall time on 1, 8 and 64 nodes of 16 cores, with the suite's seed batches and with one seed per
process (``--seed-batch 1``). Every figure is the estimator's (``qarl_bench/run/cost.py``), the one
``plan``, ``run``'s guard and its ETA print; the calibration's load average is printed with it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

os.environ.setdefault("MUJOCO_GL", "disable")

from qarl_bench.registry import build_registry  # noqa: E402
from qarl_bench.run import cost  # noqa: E402
from qarl_bench.run.batching import _by_batch  # noqa: E402
from qarl_bench.suite.resolve import resolve_file  # noqa: E402

NODES = (1, 8, 64)
CORES_PER_NODE = 16


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("suite", nargs="?", default="suites/mujoco.yaml")
    ap.add_argument("--profile", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    registry = build_registry()
    plan = resolve_file(args.suite, args.profile, registry=registry)
    cal = cost.calibration(plan.trials, log=lambda line: print(line, file=sys.stderr))
    out: dict = {"suite": args.suite, "profile": args.profile or "default", "trials": len(plan.trials),
                 "host": {**cost.host(), "machine": platform.processor() or platform.machine()},
                 "calibration_load": cal.load_words(), "by_seed_batch": {}}
    for seed_batch in (None, 1):
        rows = {}
        for n in NODES:  # the driver forms groups knowing its process count (seed_batch: auto)
            jobs = n * CORES_PER_NODE
            groups = [g for batch in _by_batch(list(plan.trials), seed_batch, jobs, registry)
                      for g in batch]
            parts = [cost.group_parts(g, cal, registry) for g in groups]
            seconds = [sum(p) for p in parts]
            rows[str(n)] = {"groups": len(groups), "training_cpu_h": sum(p[0] for p in parts) / 3600,
                            "evaluation_cpu_h": sum(p[1] for p in parts) / 3600,
                            "total_cpu_h": sum(seconds) / 3600, "dearest_group_h": max(seconds) / 3600,
                            "wall_h": cost.schedule(seconds, jobs) / 3600}
        out["by_seed_batch"]["suite" if seed_batch is None else str(seed_batch)] = rows
    print(f"{out['trials']} trials of {args.suite} ({out['profile']}); {out['calibration_load']}")
    print("| seed batch | nodes x cores | groups | training CPU-h | evaluation CPU-h | total CPU-h | "
          "dearest group h | wall h |")
    print("|---" * 8 + "|")
    for name, rows in out["by_seed_batch"].items():
        for n, row in rows.items():
            print(f"| {name} | {n} x {CORES_PER_NODE} | {row['groups']} | {row['training_cpu_h']:.0f} | "
                  f"{row['evaluation_cpu_h']:.0f} | {row['total_cpu_h']:.0f} | "
                  f"{row['dearest_group_h']:.1f} | {row['wall_h']:.1f} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
