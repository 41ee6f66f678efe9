"""Built-in executors: ``local`` (a process pool, the default), ``inline`` (this process) and ``ray``."""

from __future__ import annotations

from qarl_bench.api import ExecutorComponent
from qarl_bench.hookspecs import hookimpl


def _local(jobs: int):
    from qarl_bench.run.executor import LocalExecutor

    return LocalExecutor(jobs)


def _inline(jobs: int):
    from qarl_bench.run.executor import InlineExecutor

    return InlineExecutor()


def _ray(jobs: int, **options):
    from qarl_bench.run.ray_executor import RayExecutor, RayOptions

    return RayExecutor(jobs, RayOptions(**options))


@hookimpl
def register_executors(registry):
    registry.add_executor(ExecutorComponent(
        "local", "a pool of --jobs worker processes on this machine (default)", _local))
    registry.add_executor(ExecutorComponent(
        "inline", "every trial group in the driver process, one after another (debugging)", _inline))
    registry.add_executor(ExecutorComponent(
        "ray", "trial groups as Ray tasks on a Ray cluster (extra: qarl-bench[ray])", _ray))
