"""Where a spawned worker process starts: the watch on its driver first, the package's imports after.

A worker's imports (the registry, pydantic, numpy, torch) take a second or more on a loaded host; a
driver killed meanwhile must not leave the worker behind, so this module imports nothing but the
standard library before the watch runs.
"""

from __future__ import annotations

import os
import threading
import time

PARENT_POLL_S = 0.2


def watch_parent(driver: int) -> None:
    """Exit as soon as the driver is gone (reparented), even in the middle of a computation."""

    def watch() -> None:
        while os.getppid() == driver:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="qarl-bench-parent-watch").start()


def main(conn, driver: int) -> None:
    """The target of a local executor's worker process: the watch, then ``serve``."""
    watch_parent(driver)
    serve(conn, driver, watched=True)


def serve(conn, driver: int, watched: bool = False) -> None:
    """A worker process: the driver's ``work`` first, then groups in, events and results out, until
    the driver says stop or dies.

    The driver's pid comes as an argument, not from ``getppid()`` here: a driver killed while this
    process was still starting would otherwise be mistaken for init, and the watch would never fire.
    """
    import contextlib
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver decides what Ctrl-C means
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # stop() ends it quietly, even when forked from a CLI
    if not watched:
        watch_parent(driver)
    from qarl_bench.run.worker import process_registry

    with contextlib.suppress(Exception):  # build the process's registry while idle (cached: the
        process_registry()                 # groups reuse it); a failure recurs in the group
    try:
        work = conn.recv()  # ``run_group`` as the driver's executor was given it (a module function)
    except (EOFError, OSError):
        os._exit(1)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            os._exit(1)
        if job is None:
            return
        result = work(job, lambda event: conn.send(("event", event)))
        try:
            conn.send(("result", result))
        except (BrokenPipeError, OSError):
            os._exit(1)
