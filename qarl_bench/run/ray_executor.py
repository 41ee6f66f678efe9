"""The ``ray`` executor: each trial group is a Ray task; events come back through a Ray queue.

Connects to the cluster named by ``RAY_ADDRESS`` (``ray.init()`` semantics), or starts a local one
with ``--jobs`` CPUs. Workers read and write the run folder, so on a multi-machine cluster it must be
on a shared file system. Only the driver writes the store, as with the local executor.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Callable, Iterator

from qarl_bench.errors import UserError
from qarl_bench.run.worker import GroupJob, GroupResult, run_group


def _ray():
    try:
        import ray
        from ray.util.queue import Empty, Queue
    except ImportError:
        raise UserError("executor 'ray' needs Ray: pip install 'qarl-bench[ray]'") from None
    return ray, Queue, Empty


class RayExecutor:
    def __init__(self, jobs: int):
        self.jobs = max(1, jobs)
        self.refs: list = []

    def run(self, jobs: list[GroupJob], on_event: Callable[[tuple], None]
            ) -> Iterator[tuple[GroupJob, GroupResult]]:
        ray, Queue, Empty = _ray()
        if not ray.is_initialized():
            kwargs = {} if os.environ.get("RAY_ADDRESS") else {"num_cpus": self.jobs}
            ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
        events = Queue()

        @ray.remote(num_cpus=1)
        def work(job: GroupJob) -> GroupResult:
            return run_group(job, lambda event: events.put(event))

        pending = {work.remote(job): job for job in jobs}
        self.refs = list(pending)

        def drain() -> None:
            while True:
                try:
                    on_event(events.get_nowait())
                except Empty:
                    return

        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
                drain()
                for ref in done:
                    job = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception:
                        result = GroupResult(False, traceback.format_exc(), [{} for _ in job.trials])
                    drain()
                    yield job, result
        finally:
            drain()
            events.shutdown()

    def stop(self) -> None:
        ray, _, _ = _ray()
        for ref in self.refs:
            ray.cancel(ref, force=True)
        self.refs = []
