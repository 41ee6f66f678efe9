"""manifest.json of a run folder: what ran, on what, from which suite file and code."""

from __future__ import annotations

import importlib.metadata
import json
import platform
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from qarl_bench.store import RunFolder
from qarl_bench.version import __version__

PACKAGES = ("torch", "mujoco", "dm_control", "gymnasium", "numpy", "scipy", "pydantic", "pluggy")


def versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {"python": platform.python_version(),
                                  "qarl_bench": __version__}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name.replace("_", "-"))
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(where: Path) -> str | None:
    try:
        result = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True,
                                text=True, timeout=5, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if result.returncode != 0:
        return None
    commit = result.stdout.strip()
    return commit + ("-dirty" if changed_code(where) else "")


# The tool's own outputs: a run or report written into the checkout (the committed examples under
# reports/, run folders under runs/) is not a change of the code that computed it.
OUTPUTS = ("reports", "runs")


def changed_code(where: Path) -> list[str]:
    """Tracked files of the checkout with uncommitted changes, the tool's outputs (``OUTPUTS``) left
    out: ``git status --porcelain`` lines."""
    pathspec = [":(top)", *(f":(top,exclude){o}" for o in OUTPUTS)]
    out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *pathspec],
                         cwd=where, capture_output=True, text=True, timeout=5, check=False).stdout
    return [line for line in out.splitlines() if line.strip()]


def instruction_set() -> dict[str, Any]:
    """The CPU's vector instruction set, which picks MKL's and oneDNN's kernels (and so the last
    digits of a float computation): the widest of AVX-512, AVX2, AVX, SSE4.2 the CPU reports in
    /proc/cpuinfo, and whether it has AMX; {} where /proc/cpuinfo is not readable."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return {}
    flags: set[str] = set()
    model = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "flags" and not flags:
            flags = set(value.split())
        elif key.strip() == "model name" and not model:
            model = value.strip()
    widest = next((name for name, flag in (("avx512", "avx512f"), ("avx2", "avx2"), ("avx", "avx"),
                                           ("sse4.2", "sse4_2")) if flag in flags), "other")
    return {"vector": widest, "amx": "amx_tile" in flags, "model": model}


def profile_budgets(suite_file: Path) -> dict[str, dict[str, Any]]:
    """Every profile's seeds, budget, number of environments ("tasks"), evaluation block and the
    points of its sweeps as the suite file writes them ("default": the base suite), so that a report
    can say how far its run is from the suite's other profiles (e.g. ``paper``)."""
    import yaml

    try:
        raw = yaml.safe_load(Path(suite_file).read_text())
    except (OSError, yaml.YAMLError):
        return {}
    if not isinstance(raw, dict):
        return {}

    def entry(body: dict[str, Any], base: dict[str, Any] | None = None) -> dict[str, Any]:
        base = base or {}
        budget = body.get("budget") if isinstance(body.get("budget"), dict) else {}
        environments = body.get("environments")
        tasks = len(environments) if isinstance(environments, list) else base.get("tasks")
        evaluation = body.get("evaluation") if isinstance(body.get("evaluation"), dict) else {}
        evaluation = {**base.get("evaluation", {}), **evaluation}
        points = (_sweep_points(environments) if isinstance(environments, list)
                  else base.get("sweep_points"))
        return {"seeds": body.get("seeds", base.get("seeds")),
                "budget": {**base.get("budget", {}), **budget}, "tasks": tasks,
                "evaluation": evaluation, "sweep_points": points}

    out = {"default": entry(raw)}
    profiles = raw.get("profiles")
    for name, body in (profiles.items() if isinstance(profiles, dict) else ()):
        if isinstance(body, dict):
            out[str(name)] = entry(body, out["default"])
    return out


def _sweep_points(environments: list[Any]) -> list[int]:
    """The distinct point counts of the environments' sweeps, from the presets' robustness
    parameters and the entries' own (no model is loaded)."""
    from qarl_bench.envs.presets import dm_control_presets, gymnasium_presets

    presets = {**dm_control_presets(), **gymnasium_presets()}
    found: set[int] = set()
    for entry in environments:
        entry = {"preset": entry} if isinstance(entry, str) else entry
        if not isinstance(entry, dict):
            continue
        preset = presets.get(str(entry.get("preset")), ({}, ""))[0].get("robustness") or {}
        own = entry.get("robustness") if isinstance(entry.get("robustness"), dict) else {}
        for name in {*preset, *own}:
            merged = {**(preset.get(name) or {}), **(own.get(name) or {})}
            if isinstance(merged.get("points"), int):
                found.add(merged["points"])
    return sorted(found)


def write_manifest(run_dir: Path, plan: Any, store: Any) -> dict[str, Any]:
    """Write (or update) manifest.json; the first run's start time is kept across resumes."""
    path = RunFolder(run_dir).manifest
    previous: dict[str, Any] = {}
    if path.exists():
        try:
            previous = json.loads(path.read_text())
        except json.JSONDecodeError:
            previous = {}
    now = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    manifest = {
        "suite": plan.suite,
        "profile": plan.profile,
        "suite_file": str(plan.file),
        "suite_file_sha256": plan.file_hash,
        "overrides": list(getattr(plan, "overrides", ())),
        "resolved_suite": plan.resolved,
        "trials": [t.id for t in plan.trials],
        "profile_budgets": profile_budgets(Path(plan.file)),
        "versions": versions(),
        "git_commit": git_commit(Path(__file__).resolve().parents[1]),  # the package folder
        "host": {"name": socket.gethostname(), "platform": platform.platform(),
                 "machine": platform.machine(), "cpus": _cpus(), "argv": sys.argv,
                 "instruction_set": instruction_set()},
        "created": previous.get("created", now),
        "updated": now,
        "runs": previous.get("runs", 0) + 1,
    }
    tmp = RunFolder(run_dir).manifest_tmp
    tmp.write_text(json.dumps(manifest, indent=2, sort_keys=True))
    tmp.replace(path)
    store.set_meta("manifest", manifest)
    return manifest


def _cpus() -> int:
    try:
        import os

        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return 0
