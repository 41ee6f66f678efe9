"""Speed of qarl-bench against its peers, measured side by side in one run (``tox -e bench``).

    python benchmarks/run.py                      # every measurement (about 20 minutes on 2 cores)
    python benchmarks/run.py --quick              # a 1-2 minute smoke of every measurement
    python benchmarks/run.py --only bare training peer   # pick measurements
    python benchmarks/run.py --json out.json --markdown out.md

Measurements (each in processes of its own, one torch thread each, at most ``--jobs`` at a time):

- ``bare``: the SAC update alone, seed-updates/s for K = 1, 2, 4, 8 (2 x 256, fp32), K = 1, 8 in bf16
  and K = 1, 4, 8 with the paper's 3 x 256 networks (``speed_bare.py``), fp32 with ``update: eager``
  and ``fused`` and the fused step compiled whole (``compiled``, not a suite option) in the same
  rounds;
- ``training``: qarl-bench SAC and QARL (both players) on cheetah-run at one gradient step per env
  step, K = 1 and K = 8 (``speed_training.py``);
- ``peer``: Stable-Baselines3 SAC and SBX SAC (its JAX port, one XLA thread) on the same task with
  the same settings, in one process with qarl-bench SAC at K = 1 and 8 (eager and fused),
  alternating episode by episode;
- ``paper``: QARL at the paper's settings on cartpole-swingup, K = 1 and K = 8, throughput and
  resident memory over at least 50,000 gradient steps (``speed_paper.py``);
- ``overhead``: a ``qarl-bench run`` trial against the same agent trained directly, and the
  curriculum's update time (``speed_overhead.py``);
- ``evaluation``: evaluation env steps per CPU-second of a QARL group on cheetah-run, today's loop
  and the batched one (``evaluation.batch_width`` 8 and 20) alternating in one process, K = 1 and 8
  (``eval_rate.py``).

All rates are per core: steps summed over the K seeds of a process, per second of that process's CPU
time (a single-threaded process uses one core); wall-clock rates are kept in the JSON. The printout
ends with the ratios (qarl-bench / SBX and / SB3, training / bare, the bare update's share of the
measured matmul peak, against the authors' implementation) and which targets hold.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from speed_common import SB3_MISSING, parse_result  # noqa: E402
from speed_paper import AUTHORS_STEPS_PER_S  # noqa: E402

MEASUREMENTS = ("bare", "training", "peer", "paper", "overhead", "evaluation")


@dataclass
class Job:
    name: str
    script: str
    measurement: str
    options: dict = field(default_factory=dict)
    slots: int = 1  # cores it occupies (the framework comparison runs two processes itself)

    def command(self, quick: bool) -> list[str]:
        cmd = [sys.executable, str(HERE / self.script), self.measurement]
        cmd += ["--quick"] if quick else []
        cmd += [f"{k}={json.dumps(v)}" for k, v in self.options.items()]
        return cmd


def native_bf16() -> bool:
    """Whether this CPU computes bf16 in hardware (AVX512-BF16 or AMX); without it bf16 matmuls are
    emulated, about 10x slower than fp32 (measured on an AVX2-only AMD EPYC: 3.2 bare updates/s)."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return True  # not Linux: measure it
    return any(f in flags.split() for f in ("avx512_bf16", "amx_bf16"))


def plan(only: set[str], bf16: bool = True) -> list[list[Job]]:
    """Groups of jobs, run one group after another; inside a group up to --jobs at a time. Without
    ``bf16`` (no native bf16) the bf16 training and paper runs are left out (the bare bf16 update,
    a few seconds, still says how slow it is)."""
    throughput = []
    if "bare" in only:
        throughput += [Job("bare 2x256 fp32", "speed_bare.py", "bare",
                           {"ks": [1, 2, 4, 8], "updates": ["eager", "fused", "compiled"]})]
    if "peer" in only or "training" in only:
        # SB3 and qarl-bench SAC at K = 1 and 8 alternate in one process: the ratios' figures
        throughput += [Job("sac side by side", "speed_training.py", "side_by_side",
                           {"with_sb3": "peer" in only, "with_sbx": "peer" in only,
                            "bf16_ks": [1, 8] if bf16 else [], "fused_ks": [1, 8]})]
    if "bare" in only:
        throughput += [
            Job("bare 3x256 fp32", "speed_bare.py", "bare",
                {"ks": [1, 4, 8], "hidden": [256] * 3, "updates": ["eager", "fused", "compiled"]}),
            Job("bare 2x256 bf16", "speed_bare.py", "bare", {"ks": [1, 8], "precision": "bf16"}),
        ]
    if "training" in only:
        throughput += [Job(f"qarl K={k}", "speed_training.py", "qarl", {"k": k}) for k in (1, 8)]
    if "evaluation" in only:
        throughput += [Job("evaluation", "eval_rate.py", "rate", {"ks": [1, 8], "widths": [8, 20]})]
    groups = [throughput] if throughput else []
    if "overhead" in only:
        groups.append([Job("framework", "speed_overhead.py", "framework", slots=2),
                       Job("curriculum", "speed_overhead.py", "curriculum")])
    if "paper" in only:
        groups.append([Job(f"paper K={k}", "speed_paper.py", "paper", {"k": k}) for k in (1, 8)]
                      + ([Job("paper K=8 bf16", "speed_paper.py", "paper",
                              {"k": 8, "overrides": {"precision": "bf16"}})] if bf16 else []))
    return groups


def run_groups(groups: list[list[Job]], quick: bool, slots: int, log) -> dict[str, dict]:
    env = {**os.environ, "MUJOCO_GL": "disable", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    results: dict[str, dict] = {}
    for group in groups:
        waiting, running = list(group), {}
        while waiting or running:
            used = sum(job.slots for job in running.values())
            while waiting and (not running or used + waiting[0].slots <= slots):
                job = waiting.pop(0)
                proc = subprocess.Popen(job.command(quick), cwd=ROOT, env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                running[proc] = job
                used += job.slots
                log(f"  started {job.name}")
            finished = _wait_any(running)
            job = running.pop(finished)
            stdout, stderr = finished.communicate()
            result = parse_result(stdout)
            if finished.returncode != 0 or result is None:
                tail = "\n".join((stdout + stderr).strip().splitlines()[-15:])
                log(f"  FAILED {job.name} (exit {finished.returncode}):\n{tail}")
                results[job.name] = {"failed": True, "error": tail}
            else:
                results[job.name] = result
                log(f"  done {job.name}")
    return results


def _wait_any(running: dict) -> subprocess.Popen:
    while True:
        for proc in running:
            if proc.poll() is not None:
                return proc
        time.sleep(0.2)


# --- the report ------------------------------------------------------------------------------------
def _ok(result: dict | None) -> bool:
    return bool(result) and not result.get("failed")


def _bare(results, name, k):
    r = results.get(name)
    return r["seed_updates_per_s"].get(str(k), {}).get("cpu") if _ok(r) else None


def _train(results, name):
    r = results.get(name)
    if r is None and _ok(results.get("sac side by side")):
        r = results["sac side by side"].get(name)  # "sb3 sac", "sac K=1", "sac K=8"
    return r["seed_steps_per_s"]["cpu"] if _ok(r) else None


def _shares(results, name) -> dict[int, float]:
    """The bare update's matmul FLOP rate as a share of the measured one-thread matmul peak, by K."""
    r = results.get(name)
    if not _ok(r) or "flops" not in r:
        return {}
    return {int(k): v["share_of_peak"] for k, v in r["flops"].items()}


def _fmt(x, digits=1):
    return "-" if x is None else f"{x:.{digits}f}"


def _ratio(a, b):
    return None if a is None or b is None or b == 0 else a / b


def report(results: dict[str, dict], machine: dict) -> tuple[str, list[tuple[str, str, bool | None]]]:
    lines = [f"machine: {machine['cpu']}, {machine['cores']} cores, torch {machine['torch']} "
             f"({machine['capability']}), one torch thread per process",
             "rates: per core = summed over a process's K seeds, per second of its CPU time"]
    sb3, sbx = _train(results, "sb3 sac"), _train(results, "sbx sac")
    rows = []
    if any(n.startswith("bare") for n in results):
        lines.append("\nbare SAC update (batch 256; cheetah-run dims 17 -> 6), seed-updates/s:")
        for name, ks in (("bare 2x256 fp32", (1, 2, 4, 8)), ("bare 2x256 bf16", (1, 8)),
                         ("bare 3x256 fp32", (1, 4, 8))):
            if name in results:
                figures = "  ".join(f"K={k}: {_fmt(_bare(results, name, k))}" for k in ks)
                lines.append(f"  {name[5:]:<10} {figures}")
                shares = _shares(results, name)
                if shares:
                    peak = results[name]["matmul_peak"]["best"]
                    lines.append(f"  {'':<10} share of the matmul peak ({peak:.1f} GFLOP/s, one thread): "
                                 + "  ".join(f"K={k}: {v:.0%}" for k, v in shares.items()))
                for update in ("fused", "compiled"):
                    fused = (results[name].get("by_update", {}).get(update)
                             if _ok(results[name]) else None)
                    if fused:
                        lines.append(f"  {update:<10} " + "  ".join(
                            f"K={k}: {_fmt(f['cpu'])} ({_fmt(_ratio(f['cpu'], _bare(results, name, k)), 2)}"
                            f" x eager, {f['share_of_peak']:.0%} of peak)" for k, f in fused.items()))
    training = [n for n in ("sac K=1", "sac K=8", "sac K=1 fused", "sac K=8 fused", "sac K=1 bf16",
                            "sac K=8 bf16", "qarl K=1", "qarl K=8")
                if _train(results, n) is not None]
    if training or sb3 is not None:
        lines.append("\ntraining on cheetah-run, 1 gradient step per env step (2 x 256), seed-steps/s:")
        for name in training:
            k = int(name.split("=")[1].split()[0])
            rate = _train(results, name)
            bare = _bare(results, "bare 2x256 bf16" if name.endswith("bf16") else "bare 2x256 fp32", k)
            lines.append(f"  qarl-bench {name:<14} {_fmt(rate):>7}   / SBX {_fmt(_ratio(rate, sbx), 2):>5}"
                         f"   / SB3 {_fmt(_ratio(rate, sb3), 2):>5}"
                         f"   training / bare {_fmt(_ratio(rate, bare), 2):>5}")
        lines.append(f"  SBX SAC (JAX)             {_fmt(sbx):>7}   / SB3 {_fmt(_ratio(sbx, sb3), 2):>5}")
        lines.append(f"  SB3 SAC                   {_fmt(sb3):>7}   (SB3, SBX and qarl-bench SAC alternate "
                     "in one process)")
    papers = [n for n in ("paper K=1", "paper K=8", "paper K=8 bf16") if n in results]
    if papers:
        lines.append(f"\nQARL at the paper's settings on cartpole-swingup (authors: "
                     f"{AUTHORS_STEPS_PER_S:.0f} env steps/s per core):")
        for name in papers:
            r = results[name]
            if not _ok(r):
                lines.append(f"  {name}: failed")
                continue
            rate = r["steady_seed_steps_per_s"]["cpu"]
            lines.append(
                f"  {name}: {rate:.1f} seed-steps/s ({rate / AUTHORS_STEPS_PER_S:.2f} x authors), "
                f"{r['steady_seed_updates_per_s']['cpu']:.1f} seed-updates/s; {r['seed_updates']} "
                f"seed-updates in {r['iterations']} iterations, buffers of {r['buffer_size']}")
            lines.append(
                f"    RSS MiB: start {r['rss_start_mib']:.0f}, buffers full {r['rss_full_mib']:.0f}, "
                f"end {r['rss_end_mib']:.0f}, peak {r['peak_rss_mib']:.0f}; after full: "
                f"{r['rss_growth_after_full_kib']:+.0f} KiB over {r['updates_after_full']} "
                f"seed-updates ({r['rss_growth_kib_per_1000_updates']:+.2f} KiB per 1000)")
            lines.append(
                f"    second half after full (iteration {r['mid_iteration']} on): "
                f"{r['rss_late_growth_kib']:+.0f} KiB over {r['updates_late']} seed-updates "
                f"({r['rss_late_growth_kib_per_1000_updates']:+.2f} KiB per 1000)")
            series = r["series"]
            full_heap, end_heap = r.get("heap_full_mib"), r.get("heap_end_mib")
            if full_heap and end_heap:
                lines.append(
                    f"    malloc heap MiB, buffers full -> end: in use {full_heap['in_use']:.0f} -> "
                    f"{end_heap['in_use']:.0f}, freed but kept {full_heap['free']:.0f} -> "
                    f"{end_heap['free']:.0f}")
            step = max(1, len(series) // 8)
            lines.append("    RSS over time (iteration: MiB): " + ", ".join(
                f"{s['iteration']}: {s['rss_mib']:.0f}" for s in series[::step]))
    fw, cur = results.get("framework"), results.get("curriculum")
    iteration_s = None
    if _ok(results.get("paper K=1")):
        p = results["paper K=1"]
        iteration_s = 5000 / p["steady_seed_steps_per_s"]["cpu"]
    if _ok(fw) or _ok(cur):
        lines.append("\nframework overhead:")
    if _ok(fw):
        lines.append(
            f"  qarl-bench run vs direct ({fw['iterations']} iterations of {fw['episodes_per_phase']} "
            f"episodes per phase, QARL paper nets, 1 seed): CPU {fw['cli']['process_cpu_s']:.1f} s vs "
            f"{fw['direct']['process_cpu_s']:.1f} s -> {fw['overhead_cpu_s']:.1f} s = "
            f"{fw['overhead_share']:.1%} of this short trial")
        if fw["fixed_cpu_s"] is not None:
            lines.append(
                f"    fixed {fw['fixed_cpu_s']:.1f} s per run, {fw['per_iteration_cpu_s']:+.2f} s per "
                f"iteration ({fw['per_iteration_share']:+.1%}); in a {fw['paper_iterations']}-iteration"
                f" trial: {fw['paper_length_share']:.1%}. Loops by wall: "
                f"{fw['cli']['trial_loop_wall_s']:.1f} s vs {fw['direct']['loop_wall_s']:.1f} s")
    if _ok(cur):
        share = f" = {cur['mean_s_per_iteration'] / iteration_s:.2%} of a K=1 paper iteration" \
            if iteration_s else ""
        lines.append(f"  SelfPacedGamma: {cur['mean_s_per_iteration'] * 1e3:.1f} ms per iteration "
                     f"(an update every 3rd: mean {cur['mean_update_s'] * 1e3:.0f} ms, longest "
                     f"{cur['max_update_s'] * 1e3:.0f} ms){share}")

    ev = results.get("evaluation")
    if _ok(ev):
        lines.append(f"\nevaluation on cheetah-run ({ev['horizon']}-step episodes, nominal and vs the "
                     "adversary, one process), env steps per CPU-second:")
        for k, figures in ev["by_k"].items():
            lines.append(f"  K={k}: " + "  ".join(
                f"{name} {f['cpu']:.0f}" + ("" if name == "today" else f" ({f['x_today']:.2f} x)")
                for name, f in figures.items()))

    # targets of the speed issue
    def check(name, value, goal, text):
        rows.append((name, text, None if value is None else value >= goal))

    p1 = results.get("paper K=1")
    p8 = results.get("paper K=8")
    r1 = p1["steady_seed_steps_per_s"]["cpu"] / AUTHORS_STEPS_PER_S if _ok(p1) else None
    r8 = p8["steady_seed_steps_per_s"]["cpu"] / AUTHORS_STEPS_PER_S if _ok(p8) else None
    check("QARL paper, K=8 >= 3x authors", r8, 3.0, f"{_fmt(r8, 2)} x")
    check("QARL paper, K=1 >= 1.5x authors", r1, 1.5, f"{_fmt(r1, 2)} x")
    pb = results.get("paper K=8 bf16")
    rb = pb["steady_seed_steps_per_s"]["cpu"] / AUTHORS_STEPS_PER_S if _ok(pb) else None
    if pb is not None:
        check("QARL paper, K=8 bf16 >= 3x", rb, 3.0, f"{_fmt(rb, 2)} x (not fp32: information)")
    for name, r in (("K=1", p1), ("K=8", p8)):
        # flat: over the second half of the run after the buffers filled, RSS grew by under 1% (the
        # allocator's granularity; the authors' code grows by 40-160 KiB per gradient step, which
        # is 40,000-160,000 KiB per 1000 and GiB over such a run)
        share = r["rss_late_growth_kib"] / 1024 / r["rss_mid_mib"] if _ok(r) else None
        text = "-" if share is None else (
            f"{share:+.2%} in the 2nd half, {r['rss_late_growth_kib_per_1000_updates']:+.1f} KiB/1000 upd.")
        rows.append((f"QARL paper memory flat, {name}", text, None if share is None else share < 0.01))
    s1, s8 = _train(results, "sac K=1"), _train(results, "sac K=8")
    check("SAC K=1 >= 1.2x SBX", _ratio(s1, sbx), 1.2, f"{_fmt(_ratio(s1, sbx), 2)} x")
    check("SAC K=1 >= 1.5x SB3", _ratio(s1, sb3), 1.5, f"{_fmt(_ratio(s1, sb3), 2)} x")
    b1 = _bare(results, "bare 2x256 fp32", 1)
    check("SAC K=1 >= 85% of bare", _ratio(s1, b1), 0.85, f"{_fmt(_ratio(s1, b1), 2)}")
    check("SAC K=8 >= 1.3x SBX (fp32)", _ratio(s8, sbx), 1.3, f"{_fmt(_ratio(s8, sbx), 2)} x")
    check("SAC K=8 >= 2x SB3 (fp32)", _ratio(s8, sb3), 2.0, f"{_fmt(_ratio(s8, sb3), 2)} x")
    b8 = _train(results, "sac K=8 bf16")
    check("SAC K=8 >= 3x SB3 with bf16", _ratio(b8, sb3), 3.0,
          f"{_fmt(_ratio(b8, sb3), 2)} x (speed; learning check: README)")
    share1 = _shares(results, "bare 2x256 fp32").get(1)
    check("bare update K=1 >= 80% of peak", share1, 0.8,
          "-" if share1 is None else f"{share1:.0%} of the one-thread matmul peak")
    for update in ("fused", "compiled"):
        r3 = results.get("bare 3x256 fp32")
        r3 = r3.get("by_update", {}).get(update, {}).get("8") if _ok(r3) else None
        share8 = None if r3 is None else r3["share_of_peak"]
        check(f"bare 3x256 K=8 {update} >= 85% of peak", share8, 0.85,
              "-" if share8 is None else f"{share8:.0%} of the one-thread matmul peak")
    f1 = _train(results, "sac K=1 fused")
    check("SAC K=1 fused >= 1.2x SBX", _ratio(f1, sbx), 1.2, f"{_fmt(_ratio(f1, sbx), 2)} x")
    if _ok(fw):
        # the verdict is for a trial of the paper's length when the fixed and per-iteration costs
        # were both measured (full run), else for the short trial that was run (--quick)
        text = f"{fw['overhead_share']:.1%} of a {fw['iterations']}-iteration trial"
        share = fw["overhead_share"]
        if fw["paper_length_share"] is not None:
            text += f", {fw['paper_length_share']:.1%} of {fw['paper_iterations']}"
            share = fw["paper_length_share"]
        rows.append(("framework overhead < 5%", text, share < 0.05))
    if _ok(cur) and iteration_s:
        share = cur["mean_s_per_iteration"] / iteration_s
        rows.append(("curriculum update < 2%", f"{share:.2%}", share < 0.02))
    if _ok(ev):
        for k, figures in ev["by_k"].items():
            best = max((f["x_today"] for name, f in figures.items() if name != "today"), default=None)
            check(f"batched evaluation K={k} >= 3x today", best, 3.0,
                  "-" if best is None else f"{best:.2f} x (widest batch)")
    lines.append("\ntargets:")
    for name, text, ok in rows:
        mark = {True: "met", False: "MISSED", None: "not measured"}[ok]
        lines.append(f"  {name:<34} {text:<40} {mark}")
    return "\n".join(lines), rows


def machine_info() -> dict:
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "torch": torch.__version__,
            "capability": torch.backends.cpu.get_cpu_capability(), "python": platform.python_version()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a 1-2 minute smoke of every measurement")
    parser.add_argument("--only", nargs="+", choices=MEASUREMENTS, help="measurements to run")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                        help="processes at a time (default: 2, one per core of the reference machine)")
    parser.add_argument("--json", type=Path, help="write every result here")
    parser.add_argument("--markdown", type=Path, help="write the printout here as a fenced block")
    args = parser.parse_args(argv)
    only = set(args.only or MEASUREMENTS)
    if "peer" in only:
        import importlib.util

        if not all(importlib.util.find_spec(m) for m in ("stable_baselines3", "sbx")):
            print(f"error: {SB3_MISSING}", file=sys.stderr)
            return 2
    machine = machine_info()
    start = time.perf_counter()
    print(f"qarl-bench speed benchmark ({'quick' if args.quick else 'full'}): "
          f"{', '.join(m for m in MEASUREMENTS if m in only)}; {args.jobs} at a time", flush=True)
    bf16 = native_bf16()
    if not bf16:
        print("this CPU has no native bf16: the bf16 training and paper runs are left out", flush=True)
    results = run_groups(plan(only, bf16), args.quick, max(1, args.jobs), lambda s: print(s, flush=True))
    text, rows = report(results, machine)
    elapsed = time.perf_counter() - start
    print("\n" + text + f"\n\n(benchmark wall time {elapsed / 60:.1f} min)")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine, "quick": args.quick,
                                         "wall_s": elapsed, "results": results}, indent=1))
    if args.markdown:
        args.markdown.write_text("```\n" + text + "\n```\n")
    return 1 if any(r.get("failed") for r in results.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
