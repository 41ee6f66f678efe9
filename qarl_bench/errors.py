"""User errors (bad input: one clear line each, exit 2) as distinct from internal errors (tracebacks)."""

from __future__ import annotations

import difflib
import errno
from collections.abc import Iterable
from dataclasses import dataclass


class UserError(Exception):
    """Bad input or usage. The CLI prints ``str(error)`` and exits 2."""

    exit_code = 2


class StorageError(UserError):
    """A run folder that cannot be written (disk full, read-only): one line naming the folder and its
    free space, exit 1. What was stored stays intact; the same command resumes once there is room."""

    exit_code = 1

    @classmethod
    def writing(cls, folder, error: BaseException) -> StorageError:
        import shutil

        try:
            free = f"{shutil.disk_usage(folder).free / 2**20:,.0f} MiB free"
        except OSError:
            free = "free space unknown"
        reason = getattr(error, "strerror", None) or str(error)
        return cls(f"cannot write to {folder}: {reason} ({free}); make room (or make it writable) "
                   "and run the same command again to resume")


STORAGE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EFBIG})


def is_storage_error(error: BaseException) -> bool:
    """Whether ``error`` says that a file could not be written (torch's writer loses the errno)."""
    if isinstance(error, OSError):
        return error.errno in STORAGE_ERRNOS
    text = str(error).lower()
    if isinstance(error, RuntimeError):
        return "file write failed" in text
    if error.__class__.__name__ == "OperationalError":  # sqlite3's
        return any(s in text for s in ("disk is full", "readonly database", "disk i/o error"))
    return False


@dataclass(frozen=True)
class Problem:
    file: str
    line: int
    col: int
    message: str

    def __str__(self) -> str:
        if self.line == 0:  # not from a file: a command-line override
            return f"{self.file}: {self.message}"
        return f"{self.file}:{self.line}:{self.col}: {self.message}"


class SuiteError(UserError):
    """Every problem found in one or more suite files, each located at FILE:LINE:COL."""

    def __init__(self, problems: Iterable[Problem]):
        self.problems = sorted(set(problems), key=lambda p: (p.file, p.line, p.col, p.message))
        super().__init__("\n".join(str(p) for p in self.problems))


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """' (did you mean 'x'?)' when a close match exists, else ''."""
    matches = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {matches[0]!r}?)" if matches else ""
