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
    """The target of a local executor's worker process (``executor._worker_main`` after the watch)."""
    watch_parent(driver)
    from qarl_bench.run.executor import _worker_main

    _worker_main(conn, driver, watched=True)
