"""The host's executors ``inline`` and ``local``: trial groups in this process, or in a pool of workers.

Each meets ``qarl_bench.api.Executor``: ``run(jobs, work, on_event)`` yields ``(job, result)`` as each
group ends and ``stop()`` ends what still runs. The driver consumes the iterator, writes every event
to the store as it arrives, and calls ``stop()`` on Ctrl-C. Every event of a group is handed to
``on_event`` before its result is yielded (the result says how many there were: ``GroupResult.events``).

The local executor keeps ``jobs`` worker processes, each joined to the driver by one pipe: the driver
sends ``work`` down it once, then a group at a time; the worker sends the group's events and then its
result back up the same pipe, so a result can never overtake an event. A group that raises is caught
inside its worker and reported failed. A worker that dies (killed, out of memory, a crash in native
code) is replaced and its group retried from its last checkpoint, up to ``GroupJob.max_retries`` times;
then only that group fails, with the reason. A group running longer than ``GroupJob.timeout`` seconds
(counted from its first event, so a worker's start-up is not charged to it) is stopped and fails; so is
one whose worker has not started it (no first event) within the same timeout of being sent it (a hang
while the worker imports the plugins). A worker exits by itself within a second when the driver dies:
its watch starts before the package's imports (``worker_entry``).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import TYPE_CHECKING

from qarl_bench.api import GroupResult, LogEvent, OnEvent, Work
from qarl_bench.run import worker_entry
from qarl_bench.run.worker_entry import PARENT_POLL_S  # noqa: F401 (re-exported)

if TYPE_CHECKING:
    from qarl_bench.api import GroupJob

LATE_EVENTS_S = 60.0  # how long a result waits for the events it announced
_failed = GroupResult.failure
_watch_parent = worker_entry.watch_parent


_worker_main = worker_entry.serve


class PluginExit(BaseException):
    """A group called ``os._exit`` in the driver's process (inline): stopped as a failure instead."""

    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


@contextlib.contextmanager
def _no_exit_inline():
    """While an inline group runs: ``os._exit`` raises PluginExit (the group fails with what it
    did; the run goes on and stores it), and a fatal signal (a segfault in native code) prints the
    Python stack of what died before the process ends (``faulthandler``)."""
    import faulthandler
    import sys

    real_exit = os._exit

    def refuse(code: int = 0) -> None:
        if threading.current_thread() is threading.main_thread():
            raise PluginExit(code)
        real_exit(code)  # another thread (a parent watch) may still end the process

    was_enabled = faulthandler.is_enabled()
    os._exit = refuse
    try:
        if not was_enabled:
            with contextlib.suppress(ValueError, OSError, AttributeError):
                faulthandler.enable(file=sys.__stderr__, all_threads=False)
        yield
    finally:
        os._exit = real_exit
        if not was_enabled:
            faulthandler.disable()


class InlineExecutor:
    """Runs groups one after another in this process (``--jobs 1`` debugging, tests).

    A timeout is enforced with an alarm signal when this is the main thread. Nothing is retried: a
    group that calls ``os._exit`` fails with that reason (the run goes on); one that crashes the
    process in native code (a segfault) ends it, after the Python stack of what died is printed, and
    its trials resume on the next run as after any kill.
    """

    def __init__(self, jobs: int = 1):
        self.jobs = 1

    def run(self, jobs: Sequence[GroupJob], work: Work, on_event: OnEvent
            ) -> Iterator[tuple[GroupJob, GroupResult]]:
        for job in jobs:
            try:
                with _alarm(job.timeout), _no_exit_inline():
                    result = work(job, on_event)
            except PluginExit as exc:
                result = _failed(job, f"the group called os._exit({exc.code}) (under --executor inline "
                                      "the run's own process; stored failed, not retried)")
            yield job, result

    def stop(self) -> None:
        pass


class GroupTimeout(Exception):
    pass


class _alarm:
    def __init__(self, seconds: float | None):
        self.seconds = seconds if threading.current_thread() is threading.main_thread() else None

    def __enter__(self) -> None:
        if self.seconds:
            def expire(signum, frame):
                raise GroupTimeout(f"the group ran past its timeout of {self.seconds:g} s")

            self.previous = signal.signal(signal.SIGALRM, expire)
            signal.setitimer(signal.ITIMER_REAL, self.seconds)

    def __exit__(self, *exc: object) -> None:
        if self.seconds:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)


@dataclass
class _Worker:
    process: mp.process.BaseProcess
    conn: Connection
    job: GroupJob | None = None
    deaths: int = 0  # deaths of earlier workers on this job
    started: float | None = None  # when the group's first event came (its timeout counts from there)
    assigned: float = 0.0  # when the group was sent (its worker's start-up has the same timeout)
    received: int = 0  # events of this attempt so far
    result: GroupResult | None = None  # a result waiting for events it announced
    result_at: float = 0.0

    def assign(self, job: GroupJob, deaths: int) -> None:
        self.job, self.deaths, self.started = job, deaths, None
        self.received, self.result, self.assigned = 0, None, time.monotonic()
        self.conn.send(job)

    def finish(self) -> tuple[GroupJob, GroupResult]:
        assert self.job is not None and self.result is not None
        done = self.job, self.result
        self.job, self.result = None, None
        return done


def describe_exit(code: int | None) -> str:
    if code is None:
        return "vanished"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"was killed by {name}"
    return f"exited with code {code}"


class LocalExecutor:
    """``jobs`` worker processes (spawned, so torch and MuJoCo start clean), one pipe each."""

    # Tests that fork their driver from a process with everything imported fork its workers too, to
    # spare an interpreter start per worker; a run always spawns.
    start_method = "spawn"

    def __init__(self, jobs: int):
        self.jobs = max(1, jobs)
        self.context = mp.get_context(self.start_method)
        self.workers: list[_Worker] = []
        self.leaving: list[_Worker] = []
        self.work: Work | None = None

    def _spawn(self) -> _Worker:
        ours, theirs = self.context.Pipe(duplex=True)
        process = self.context.Process(target=worker_entry.main, args=(theirs, os.getpid()),
                                       name="qarl-bench-worker", daemon=True)
        process.start()
        theirs.close()  # so that the worker's death reads as end-of-file here
        with contextlib.suppress(OSError):  # one that dies at once reads as dead when it gets a group
            ours.send(self.work)  # received after its parent watch starts (``worker_entry.serve``)
        worker = _Worker(process, ours)
        self.workers.append(worker)
        return worker

    def _retire(self, worker: _Worker, kill: bool = False) -> None:
        """Stop a worker: killed at once, or told to exit and joined at the end (not waited for)."""
        self.workers.remove(worker)
        if kill:
            worker.process.kill()
            worker.process.join(timeout=10)
        else:
            with contextlib.suppress(OSError):
                worker.conn.send(None)
            self.leaving.append(worker)
        worker.conn.close()

    def run(self, jobs: Sequence[GroupJob], work: Work, on_event: OnEvent
            ) -> Iterator[tuple[GroupJob, GroupResult]]:
        self.work = work
        queue: deque[tuple[GroupJob, int]] = deque((job, 0) for job in jobs)
        try:
            for _ in range(min(self.jobs, len(jobs))):
                self._spawn()
            while queue or any(w.job is not None for w in self.workers):
                for worker in list(self.workers):
                    if worker.job is None:
                        if not queue:  # nothing left for it: let it go now, not at the end
                            self._retire(worker)
                            continue
                        try:
                            worker.assign(*queue.popleft())
                        except OSError:  # it died while idle: the death counts against no group
                            queue.appendleft((worker.job, worker.deaths))
                            self._retire(worker, kill=True)
                            self._spawn()
                busy = [w for w in self.workers if w.job is not None]
                if not busy:
                    continue
                wait([w.conn for w in busy] + [w.process.sentinel for w in busy],
                     timeout=self._next_deadline(busy))
                for worker in busy:
                    yield from self._collect(worker, on_event, queue)
        finally:
            self.stop()

    @staticmethod
    def _next_deadline(busy: list[_Worker]) -> float:
        now = time.monotonic()
        left = [(w.assigned if w.started is None else w.started) + w.job.timeout - now
                for w in busy if w.job.timeout]
        return max(0.0, min([1.0, *left]))

    def _collect(self, worker: _Worker, on_event: OnEvent,
                 queue: deque[tuple[GroupJob, int]]) -> Iterator[tuple[GroupJob, GroupResult]]:
        job = worker.job
        assert job is not None
        try:
            while worker.conn.poll():
                kind, payload = worker.conn.recv()
                if kind == "event":
                    if worker.started is None:
                        worker.started = time.monotonic()
                    worker.received += 1
                    on_event(payload)
                else:
                    worker.result, worker.result_at = payload, time.monotonic()
                if worker.result is not None and worker.received >= worker.result.events:
                    yield worker.finish()
                    return
        except (EOFError, OSError):  # the worker died; what it sent before is handled above
            yield from self._died(worker, on_event, queue)
            return
        now = time.monotonic()
        if worker.result is not None:
            if now - worker.result_at > LATE_EVENTS_S:  # the driver finds what is missing
                yield worker.finish()
        elif job.timeout and worker.started is not None and now - worker.started > job.timeout:
            self._retire(worker, kill=True)
            if queue:
                self._spawn()
            yield job, _failed(job, f"the group ran past its timeout of {job.timeout:g} s and was "
                                    "stopped")
        elif job.timeout and worker.started is None and now - worker.assigned > job.timeout:
            self._retire(worker, kill=True)  # it hung while starting (importing the plugins?)
            if queue:
                self._spawn()
            yield job, _failed(job, f"the worker process did not start the group within its timeout "
                                    f"of {job.timeout:g} s (stuck while starting, e.g. loading the "
                                    "plugins) and was stopped")

    def _died(self, worker: _Worker, on_event: OnEvent,
              queue: deque[tuple[GroupJob, int]]) -> Iterator[tuple[GroupJob, GroupResult]]:
        worker.process.join(timeout=10)
        how = describe_exit(worker.process.exitcode)
        self._retire(worker, kill=True)
        job = worker.job
        assert job is not None
        if worker.result is not None:  # it had finished; the driver finds what is missing
            yield worker.finish()
            return
        deaths = worker.deaths + 1
        if deaths <= job.max_retries:
            queue.appendleft((job, deaths))
            on_event(LogEvent(job.id, f"the worker process {how}; retrying from the last "
                                      f"checkpoint ({deaths} of {job.max_retries})"))
        else:
            yield job, _failed(job, f"the worker process {how} ({deaths} time(s), "
                                    f"{job.max_retries} retries allowed)")
        if queue:
            self._spawn()

    def stop(self) -> None:
        for worker in self.workers:
            if worker.process.is_alive():
                worker.process.terminate()
        for worker in self.workers + self.leaving:
            worker.process.join(timeout=5)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(timeout=5)
            worker.conn.close()
        self.workers, self.leaving = [], []
