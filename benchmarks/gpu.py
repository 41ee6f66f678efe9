"""The GPU path's speed figures in one process, and the paper profile extrapolated to one GPU
(``benchmarks/gpu.sh`` runs this beside the learning check and the CUDA batch-independence tests).

    python benchmarks/gpu.py [--device cuda] [--quick] [--out gpu-speed.json]

- ``bare``: the stacked SAC update alone (the paper's 3 x 256 networks, batch 256, cheetah-run's
  dimensions), seed-updates/s at K = 1, 8, 40, ``update: eager`` and ``update: fused`` (on CUDA the
  fused update is replayed as a CUDA graph; ``graph`` says whether it was, ``fallback`` why not),
  interleaved in rounds; and one CPU core's eager update at K = 1 in the same process (the
  reference of the issue's ">= 20x one CPU core" at K = 40).
- ``training``: end-to-end SAC on cheetah-run (2 x 256, one gradient step per env step, as
  ``speed_training.py``) at K = 8 and 40 on the device (fused), against K = 1 and 8 on one CPU
  core (eager), env steps summed over seeds per wall second and per CPU second of the process.
- ``env``: cheetah-run env steps per CPU second of one core (the physics stays on the CPU).
- ``extrapolation``: the paper profile's plan (``suites/mujoco.yaml --profile paper``) priced on one
  GPU beside 16 cores: see ``extrapolate``.

Rates on the device are per wall second with the device synchronised at each window's end; a CPU
figure is per second of this process's CPU time, one torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from speed_common import Clock, load_average, one_thread  # noqa: E402

PAPER = dict(suite=str(HERE.parent / "suites" / "mujoco.yaml"), profile="paper")


def _sync(device: str) -> None:
    import torch

    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _rate(player, k: int, device: str, window: float) -> tuple[float, float]:
    """(seed-updates per wall second, per CPU second) over one window."""
    _sync(device)
    clock, n = Clock().start(), 0
    while clock.read()[1] < window:
        player.update()
        n += 1
    _sync(device)
    cpu, wall = clock.read()
    return n * k / wall, n * k / cpu


def bare(device: str, ks=(1, 8, 40), hidden=(256, 256, 256), rounds: int = 3,
         window: float = 1.0) -> dict:
    from speed_bare import make_player

    players = {(u, k): make_player(k, hidden, update=u, device=device)
               for k in ks for u in ("eager", "fused")}
    cpu_reference = make_player(1, hidden)  # one core, eager: today's path
    rates: dict[tuple, list[tuple[float, float]]] = {key: [] for key in [*players, ("cpu", 1)]}
    for _ in range(rounds):
        for key, player in players.items():
            rates[key].append(_rate(player, key[1], device, window))
        rates[("cpu", 1)].append(_rate(cpu_reference, 1, "cpu", window))
    out: dict = {"hidden": list(hidden), "batch_size": 256, "rounds": rounds, "window_s": window}
    for (u, k), values in rates.items():
        figure = {"wall": statistics.median(v[0] for v in values),
                  "cpu": statistics.median(v[1] for v in values)}
        if u == "fused":
            fused = players[(u, k)]._fused
            figure.update(graph=bool(fused._graphs) and fused.fallback is None,
                          fallback=fused.fallback)
        out.setdefault(u if u != "cpu" else "cpu_core", {})[str(k)] = figure
    core = out["cpu_core"]["1"]["cpu"]
    out["x_one_cpu_core"] = {u: {k: f["wall"] / core for k, f in out[u].items()}
                             for u in ("eager", "fused")}
    return out


def training(device: str, quick: bool) -> dict:
    import speed_training

    runs = {}
    for k in (8, 40):
        runs[f"{device} fused K={k}"] = speed_training.sac(
            quick=quick, k=k, overrides={"device": device, "update": "fused"})
    for k in (1, 8):
        runs[f"cpu eager K={k}"] = speed_training.sac(quick=quick, k=k)
    core = runs["cpu eager K=1"]["seed_steps_per_s"]["cpu"]
    return {"runs": runs, "cpu_core_seed_steps_per_s": core,
            "x_one_cpu_core": {name: r["seed_steps_per_s"]["wall"] / core
                               for name, r in runs.items() if not name.startswith("cpu")}}


def env_rate(window: float = 1.0) -> float:
    import numpy as np

    from qarl_bench.envs import load

    env = load("cheetah-run", horizon=500)
    env.reset(0)
    zero_p = np.zeros(env.spec.protagonist_action_dim)
    zero_a = np.zeros(env.spec.adversary_action_dim) if env.spec.adversary_action_dim else None
    clock, n = Clock().start(), 0
    while clock.read()[0] < window:
        _, _, term, trunc = env.step(zero_p, zero_a)
        n += 1
        if term or trunc:
            env.reset(n)
    return n / clock.read()[0]


def extrapolate(totals: dict, update_rate: float, train_rate: float, env_per_core: float,
                cores: int = 16) -> dict:
    """GPU-hours of the paper profile on one GPU beside ``cores`` CPU cores.

    ``pipelined``: the gradient updates at the stacked graph rate (``update_rate``, seed-updates/s
    at K = 40) overlap the training env steps, which ``cores`` single-threaded processes step
    (``env_per_core``); the evaluation's env steps run on the same cores. The larger of the update
    time and the training env time, plus the evaluation time: an estimate that assumes the cores
    keep the device fed (item 4 of issue 29, env processes, is what would make that so).
    ``one_process``: the measured end-to-end rate of one K = 40 process (``train_rate``) for the
    training, and the evaluation on the ``cores`` cores, with no overlap: what one process per
    GPU gives today.
    """
    updates_h = totals["updates"] / update_rate / 3600
    env_h = totals["env_steps"] / (cores * env_per_core) / 3600
    eval_h = totals["eval_env_steps"] / (cores * env_per_core) / 3600
    return {"totals": totals, "cores": cores,
            "update_hours": updates_h, "training_env_hours": env_h, "evaluation_hours": eval_h,
            "pipelined_gpu_hours": max(updates_h, env_h) + eval_h,
            "one_process_gpu_hours": totals["env_steps"] / train_rate / 3600 + eval_h,
            "target_gpu_hours": 24.0}


def paper_totals() -> dict:
    from qarl_bench.suite.resolve import resolve_file

    return resolve_file(PAPER["suite"], profile=PAPER["profile"]).totals()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--quick", action="store_true", help="short windows, small K: a smoke")
    parser.add_argument("--out", default="gpu-speed.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "disable")
    one_thread()
    import torch

    started, load = time.perf_counter(), load_average()
    ks = (1, 2) if args.quick else (1, 8, 40)
    result: dict = {"device": args.device, "quick": args.quick, "torch": torch.__version__,
                    "device_name": (torch.cuda.get_device_name() if args.device.startswith("cuda")
                                    else "cpu"),
                    "load_before": load}
    result["bare"] = bare(args.device, ks=ks, hidden=(16, 16) if args.quick else (256, 256, 256),
                          rounds=1 if args.quick else 3, window=0.05 if args.quick else 1.0)
    print(f"bare update {result['bare']['hidden']}: " + json.dumps(result["bare"]["x_one_cpu_core"]),
          flush=True)
    result["training"] = None if args.quick else training(args.device, quick=False)
    result["env_steps_per_cpu_s"] = env_rate(0.2 if args.quick else 1.0)
    top = str(max(ks))
    fused = result["bare"]["fused"][top]["wall"]
    train = (result["training"]["runs"][f"{args.device} fused K=40"]["seed_steps_per_s"]["wall"]
             if result["training"] else float("nan"))
    result["extrapolation"] = extrapolate(paper_totals(), fused, train, result["env_steps_per_cpu_s"])
    result["targets"] = {
        "bare K=40 >= 20x one CPU core": result["bare"]["x_one_cpu_core"]["fused"][top] >= 20,
        "paper profile <= 24 GPU-hours": result["extrapolation"]["pipelined_gpu_hours"] <= 24}
    result.update(load_after=load_average(), wall_s=time.perf_counter() - started)
    Path(args.out).write_text(json.dumps(result, indent=1, default=str))
    ex = result["extrapolation"]
    print(f"paper profile on one GPU + {ex['cores']} cores: {ex['pipelined_gpu_hours']:.1f} GPU-hours "
          f"pipelined (updates {ex['update_hours']:.1f} h, training env {ex['training_env_hours']:.1f} "
          f"h, evaluation {ex['evaluation_hours']:.1f} h); one K=40 process: "
          f"{ex['one_process_gpu_hours']:.1f} h; target <= 24", flush=True)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
