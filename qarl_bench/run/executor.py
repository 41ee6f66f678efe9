"""Executors run trial groups and hand their events and results back to the driver.

An executor is ``make(jobs) -> object`` with ``run(jobs, on_event) -> Iterator[(GroupJob, GroupResult)]``
and ``stop()``. The driver consumes the iterator, writes every event to the store as it arrives, and
calls ``stop()`` on Ctrl-C. The local executor is a process pool. A group that raises is caught inside
its worker and reported as failed; a worker process that dies (killed, out of memory) breaks the pool,
and every group still in it is reported failed with that reason (``--rerun-failed`` resumes them from
their checkpoints).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from qarl_bench.run.worker import GroupJob, GroupResult, run_group

_events: mp.Queue | None = None


def _init_worker(events: mp.Queue) -> None:
    global _events
    _events = events
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver decides what Ctrl-C means
    parent = os.getppid()

    def watch_parent() -> None:  # a driver killed outright must not leave workers training on
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch_parent, daemon=True, name="qarl-bench-parent-watch").start()


def _emit(event: tuple) -> None:
    assert _events is not None
    _events.put(event)


def _work(job: GroupJob) -> GroupResult:
    return run_group(job, _emit)


class InlineExecutor:
    """Runs groups one after another in this process (``--jobs 1`` debugging, tests)."""

    def __init__(self, jobs: int = 1):
        self.jobs = 1

    def run(self, jobs: list[GroupJob], on_event: Callable[[tuple], None]
            ) -> Iterator[tuple[GroupJob, GroupResult]]:
        for job in jobs:
            yield job, run_group(job, on_event)

    def stop(self) -> None:
        pass


class LocalExecutor:
    """A pool of ``jobs`` worker processes (spawned, so torch and MuJoCo start clean)."""

    def __init__(self, jobs: int):
        self.jobs = max(1, jobs)
        self.context = mp.get_context("spawn")
        self.pool: ProcessPoolExecutor | None = None

    def run(self, jobs: list[GroupJob], on_event: Callable[[tuple], None]
            ) -> Iterator[tuple[GroupJob, GroupResult]]:
        events: mp.Queue = self.context.Queue()
        self.pool = ProcessPoolExecutor(max_workers=min(self.jobs, max(1, len(jobs))),
                                        mp_context=self.context, initializer=_init_worker,
                                        initargs=(events,))
        pending: dict[Future, GroupJob] = {self.pool.submit(_work, job): job for job in jobs}
        try:
            while pending:
                done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                self._drain(events, on_event)
                for future in done:
                    job = pending.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        result = GroupResult(False, "the worker process died (killed or out of "
                                                    "memory)", [{} for _ in job.trials])
                    except Exception:
                        result = GroupResult(False, traceback.format_exc(),
                                             [{} for _ in job.trials])
                    self._drain(events, on_event)
                    yield job, result
        finally:
            self._drain(events, on_event)
            self.stop()

    @staticmethod
    def _drain(events: mp.Queue, on_event: Callable[[tuple], None]) -> None:
        while True:
            try:
                on_event(events.get_nowait())
            except queue.Empty:
                return
            except (EOFError, OSError):
                return

    def stop(self) -> None:
        if self.pool is None:
            return
        processes = list(getattr(self.pool, "_processes", {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)
        self.pool = None
