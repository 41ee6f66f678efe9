"""A test plugin folder of its own: a plugin whose import hangs in a worker process (while
``QARL_BENCH_TEST_HANG`` is set), as a plugin waiting on a network share or a lock might."""

from __future__ import annotations

import multiprocessing
import os
import time

if os.environ.get("QARL_BENCH_TEST_HANG") and multiprocessing.parent_process() is not None:
    while True:
        time.sleep(1)
