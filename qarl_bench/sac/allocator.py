"""Keep freed memory in the process instead of returning it to the system after every update.

A batched update allocates and frees activations of several MiB each, many times per gradient step.
glibc's malloc serves blocks that large with fresh ``mmap`` pages (or trims them off its heap at
once), so every step pays page faults and kernel time to zero the same memory again: about 6% of a
K = 8 update on the development machine (2,600 page faults per update, 4 ms of 67 ms in the kernel).
Raising the mmap and trim thresholds lets freed blocks be reused; the process's resident memory
then stays at its high-water mark, which a training process reaches within its first updates.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD = 32 * 2**20  # glibc's largest allowed; bigger blocks (replay buffers) stay mmapped
_TRIM_THRESHOLD = 512 * 2**20
_done: bool | None = None


def keep_freed_memory() -> bool:
    """Tune glibc's malloc once per process; True when it applied (Linux with glibc), else a no-op."""
    global _done
    if _done is None:
        _done = False
        if sys.platform.startswith("linux"):
            try:
                libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
                _done = bool(libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD)) and bool(
                    libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD))
            except (OSError, AttributeError):  # another C library (musl), or no mallopt
                _done = False
    return _done
