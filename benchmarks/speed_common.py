"""What every speed measurement shares: one thread, clocks, resident memory, and the worker protocol.

Each measurement runs in a process of its own (``benchmarks/run.py`` starts them): one torch thread,
fresh memory for the resident-memory figures, and one single-threaded process per core, as the
peers run. Rates are given per second of the process's own CPU time (``cpu``: what one dedicated
core delivers, the figure the targets speak of) and per second of wall time (``wall``: what this
shared machine delivered while it ran).

A worker is ``python benchmarks/speed_<name>.py <measurement> [--quick]``; it prints its result as
one line ``RESULT {json}`` on stdout.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
# SBX (JAX): the CPU backend with one compute thread, as the peers and qarl-bench run (set before jax
# is imported; XLA's Eigen pool is otherwise as wide as the machine)
os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

RESULT_PREFIX = "RESULT "
SB3_MISSING = ("Stable-Baselines3 or SBX is not installed: the peer measurement needs both "
               "(pip install -e '.[bench]', or pip install stable-baselines3 sbx-rl psutil)")


def one_thread() -> None:
    import torch

    torch.set_num_threads(1)


@dataclass
class Clock:
    """Process CPU time and wall time since ``start``."""

    cpu0: float = 0.0
    wall0: float = 0.0

    def start(self) -> Clock:
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()
        return self

    def read(self) -> tuple[float, float]:
        return time.process_time() - self.cpu0, time.perf_counter() - self.wall0


def rates(count: float, cpu: float, wall: float) -> dict[str, float]:
    return {"cpu": count / cpu if cpu > 0 else float("nan"),
            "wall": count / wall if wall > 0 else float("nan")}


def rss_mib() -> float:
    """Resident memory of this process now, MiB."""
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def peak_rss_mib() -> float:
    """The process's high-water mark of resident memory, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def malloc_heap_mib() -> dict | None:
    """glibc's own account of its heap, MiB: ``in_use`` (live allocations, mmapped blocks included)
    and ``free`` (freed but kept in the heap); None where mallinfo2 is missing (not glibc >= 2.33).
    RSS growth that shows up as ``free`` is memory the allocator keeps, not memory the program holds."""
    import ctypes
    import ctypes.util

    class MallInfo2(ctypes.Structure):
        _fields_ = [(name, ctypes.c_size_t) for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
            "fordblks", "keepcost")]

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.mallinfo2.restype = MallInfo2
    except (OSError, AttributeError):
        return None
    info = libc.mallinfo2()
    return {"in_use": (info.uordblks + info.hblkhd) / 2**20, "free": info.fordblks / 2**20,
            "arena": info.arena / 2**20, "mmapped": info.hblkhd / 2**20}


def load_average() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover - not on Linux
        return float("nan")


def require_sb3():
    try:
        import stable_baselines3
    except ImportError:
        raise SystemExit(SB3_MISSING) from None
    return stable_baselines3


def require_sbx():
    try:
        import sbx
    except ImportError:
        raise SystemExit(SB3_MISSING) from None
    return sbx


def emit(result: dict) -> None:
    """Hand the result to ``run.py`` (the last RESULT line of the worker's output counts)."""
    print(RESULT_PREFIX + json.dumps(result), flush=True)


def parse_result(stdout: str) -> dict | None:
    lines = [line for line in stdout.splitlines() if line.startswith(RESULT_PREFIX)]
    return json.loads(lines[-1][len(RESULT_PREFIX):]) if lines else None


def worker_main(measurements: dict, argv: list[str] | None = None) -> None:
    """``speed_<name>.py <measurement> [--quick] [key=value ...]``: run one and emit its result."""
    import argparse

    parser = argparse.ArgumentParser()
    parser.add_argument("measurement", choices=sorted(measurements))
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("options", nargs="*", help="key=value, passed to the measurement")
    args = parser.parse_intermixed_args(argv)
    options = {}
    for item in args.options:
        key, _, value = item.partition("=")
        options[key] = json.loads(value)
    one_thread()
    load = load_average()
    result = measurements[args.measurement](quick=args.quick, **options)
    result.update({"measurement": args.measurement, "quick": args.quick,
                   "load_before": load, "load_after": load_average(), "python": sys.version.split()[0]})
    emit(result)
