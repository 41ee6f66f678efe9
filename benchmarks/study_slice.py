"""A slice of the paper study as the yardstick of its cost: one task of ``suites/mujoco.yaml``'s paper
profile through ``qarl-bench run``, today's defaults and the recommended new settings side by side.

    python benchmarks/study_slice.py                    # the full slice: about 3 CPU-hours per arm
    python benchmarks/study_slice.py --seeds 2 --episodes 10 --points 2 --json out.json

The slice: cheetah-run, every algorithm of the paper profile (``--algorithms`` picks labels), 5 seeds,
the paper's networks, batch and budget per iteration, 2 iterations, then the paper's evaluation
(stochastic, 20 episodes per point, nominal, adversary, sweeps, grid) with ``--points`` values per
robustness parameter (the profile's 11: a grid of 121 points). Two arms, one after the other, each
in a fresh run folder under ``--out`` (``--parallel``: both at once, under the same load):

- ``today``: the profile as it is;
- ``new``: ``update: fused`` on every algorithm that takes it and ``evaluation.batch_width`` =
  ``--width`` (default: the episodes per point, so a point's episodes of a seed play at once).

Each arm reports CPU-seconds: ``training`` (every group's, from its final checkpoint, which holds the
group's CPU time when training ended), ``evaluation`` (the group's whole CPU time in the store,
trials.cpu_s, less its training) and ``process_tree`` (the ``qarl-bench run`` process and every
worker it waited for: imports, environment building and the driver included). Only CPU time is
compared: this machine is shared, so wall times say little. The two arms train and evaluate
different numbers (both options change numbers, README "Performance"), so their returns are not
compared here.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUITE = ROOT / "suites" / "mujoco.yaml"
TASK = "cheetah-run"
PARAMETERS = ("torso_mass", "friction")  # the cheetah-run preset's robustness parameters


def slice_overrides(args) -> list[str]:
    out = [f"include=[{{environment: {TASK}}}]", f"seeds={args.seeds}",
           f"budget.iterations={args.iterations}", f"evaluation.episodes={args.episodes}"]
    if args.algorithms:
        out[0] = f"include=[{{environment: {TASK}, algorithm: [{', '.join(args.algorithms)}]}}]"
    if args.points is not None:
        out += [f"environments[{TASK}].robustness.{p}.points={args.points}" for p in PARAMETERS]
    return out


def fused_overrides(base: list[str]) -> list[str]:
    """``update=fused`` on every algorithm entry of the paper profile whose parameters take it."""
    from qarl_bench.errors import UserError
    from qarl_bench.suite.resolve import resolve_file

    entries = len(resolve_file(SUITE, "paper").resolved["algorithms"])
    out = []
    for i in range(entries):
        option = f"algorithms[{i}].params.update=fused"
        try:
            resolve_file(SUITE, "paper", overrides=[*base, option])
        except UserError:
            continue  # e.g. MixedNE-LD: its SGLD actors have no fused step
        out.append(option)
    return out


def start_arm(name: str, folder: Path, overrides: list[str], jobs: int) -> subprocess.Popen:
    if folder.exists():
        shutil.rmtree(folder)
    cmd = [sys.executable, "-m", "qarl_bench.cli", "run", str(SUITE), "--profile", "paper",
           "--out", str(folder), "--jobs", str(jobs), "--plain", "--yes"]
    for option in overrides:
        cmd += ["--set", option]
    print(f"[{name}] {' '.join(cmd)}", flush=True)
    with open(folder.parent / f"{name}.log", "w") as log:
        return subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, "MUJOCO_GL": "disable"})


def finish_arm(name: str, proc: subprocess.Popen, folder: Path, overrides: list[str],
               start: float, waited: tuple | None = None) -> dict:
    """Wait for the arm's ``qarl-bench run`` (or take ``waited``, its (status, rusage) from an
    earlier wait4); its process tree's CPU time from wait4's rusage."""
    status, usage = waited if waited is not None else os.wait4(proc.pid, 0)[1:]
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"[{name}] qarl-bench run exited {proc.returncode}: see "
                         f"{folder.parent / f'{name}.log'}")
    return {"overrides": overrides, "wall_s": wall,
            "process_tree_cpu_s": usage.ru_utime + usage.ru_stime, **store_costs(folder)}


def store_costs(folder: Path) -> dict:
    import torch

    with sqlite3.connect(folder / "results.sqlite") as db:
        trials = db.execute("SELECT id, status, cpu_s FROM trials").fetchall()
        points = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    groups: dict[Path, float] = {}
    for trial_id, status, cpu in trials:
        if status != "done":
            raise SystemExit(f"trial {trial_id} is {status}")
        groups[(folder / "trials" / trial_id / "checkpoint.pt").resolve().parent] = cpu
    training = evaluation = 0.0
    for group, total in groups.items():
        state = torch.load(group / "checkpoint.pt", map_location="cpu", weights_only=True)
        training += state["cpu_s"]
        evaluation += total - state["cpu_s"]
    return {"trials": len(trials), "groups": len(groups), "evaluation_rows": points,
            "training_cpu_s": training, "evaluation_cpu_s": evaluation,
            "groups_cpu_s": training + evaluation}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes per point")
    parser.add_argument("--points", type=int, default=None,
                        help="values per robustness parameter (default: the profile's 11)")
    parser.add_argument("--algorithms", nargs="+", help="labels of the paper profile (default: all)")
    parser.add_argument("--width", type=int, default=None,
                        help="evaluation.batch_width of the new arm (default: --episodes)")
    parser.add_argument("--arms", nargs="+", default=["today", "new"], choices=["today", "new"])
    parser.add_argument("--jobs", type=int, default=2, help="worker processes of each arm")
    parser.add_argument("--parallel", action="store_true",
                        help="run the arms at the same time (each with --jobs workers)")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study-slice")
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args(argv)
    base = slice_overrides(args)
    width = args.width or args.episodes
    arms = {"today": base, "new": [*base, *fused_overrides(base), f"evaluation.batch_width={width}"]}
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    if args.parallel:  # every arm at once, each with --jobs workers, under the same load
        start = time.perf_counter()
        procs = {name: start_arm(name, args.out / name, arms[name], args.jobs) for name in args.arms}
        by_pid = {proc.pid: name for name, proc in procs.items()}
        while by_pid:  # in the order they end, so that each arm's wall time is its own
            pid, status, usage = os.wait4(-1, 0)
            if pid in by_pid:
                name = by_pid.pop(pid)
                results[name] = finish_arm(name, procs[name], args.out / name, arms[name], start,
                                           (status, usage))
    for name in args.arms:
        if not args.parallel:
            start = time.perf_counter()
            proc = start_arm(name, args.out / name, arms[name], args.jobs)
            results[name] = finish_arm(name, proc, args.out / name, arms[name], start)
        r = results[name]
        print(f"[{name}] training {r['training_cpu_s']:.0f} CPU s, evaluation {r['evaluation_cpu_s']:.0f} "
              f"CPU s (groups {r['groups_cpu_s']:.0f}); process tree {r['process_tree_cpu_s']:.0f} CPU s; "
              f"wall {r['wall_s']:.0f} s", flush=True)
    if len(results) == 2:
        t, n = results["today"], results["new"]
        ratios = {key: n[key] / t[key] for key in ("training_cpu_s", "evaluation_cpu_s", "groups_cpu_s",
                                                   "process_tree_cpu_s") if t[key] > 0}
        results["new / today"] = ratios
        print("new / today: " + ", ".join(f"{k[:-6]} {v:.2f}" for k, v in ratios.items()))
    if args.json:
        args.json.write_text(json.dumps({
            "slice": {"task": TASK, "seeds": args.seeds, "iterations": args.iterations,
                      "episodes": args.episodes, "points": args.points, "width": width,
                      "algorithms": args.algorithms or "all", "jobs": args.jobs,
                      "parallel": args.parallel},
            "machine": {"cpu": _cpu(), "cores": os.cpu_count(), "load_average": os.getloadavg()},
            "results": results}, indent=1) + "\n")
    return 0


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


if __name__ == "__main__":
    sys.exit(main())
