"""Progress of a run: a live table on a terminal (rich), plain log lines otherwise."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any

from rich import box
from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text


@dataclass
class GroupView:
    label: str
    iterations: int
    iteration: int = 0
    rate: float | None = None
    phase: str = "queued"
    started: float = field(default_factory=time.monotonic)


class Progress:
    """Counts trials done / running / failed, shows each running group's env steps/s and an ETA."""

    def __init__(self, total: int, done: int = 0, live: bool | None = None, stream=None):
        self.stream = stream or sys.stderr
        self.total, self.done, self.failed = total, done, 0
        self.groups: dict[str, GroupView] = {}
        self.start = time.monotonic()
        self.live_mode = self.stream.isatty() if live is None else live
        self.console = Console(file=self.stream)
        self.live: Live | None = None
        self.last_line = 0.0
        self.finished_here = 0

    def __enter__(self) -> Progress:
        if self.live_mode:
            self.live = Live(console=self.console, refresh_per_second=2, transient=False,
                             get_renderable=self._table)
            self.live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.live is not None:
            self.live.refresh()
            self.live.__exit__(*exc)

    def add_group(self, gid: str, label: str, iterations: int) -> None:
        self.groups[gid] = GroupView(label, iterations)

    def update(self, gid: str, info: dict[str, Any]) -> None:
        view = self.groups.get(gid)
        if view is None:
            return
        if view.phase == "queued":
            view.started = time.monotonic()
        view.phase = info.get("phase", view.phase)
        view.iteration = info.get("iteration", view.iteration)
        if info.get("env_steps_per_s") is not None:
            view.rate = info["env_steps_per_s"]
        self._refresh(gid)

    def note(self, gid: str, text: str) -> None:
        view = self.groups.get(gid)
        self._line(f"{view.label if view else gid}: {text}", force=True)

    def group_finished(self, gid: str, n_trials: int, ok: bool) -> None:
        self.groups.pop(gid, None)
        if ok:
            self.done += n_trials
        else:
            self.failed += n_trials
        self.finished_here += n_trials
        self._line(f"{'done' if ok else 'FAILED'}: {n_trials} trial(s); "
                   f"{self.done}/{self.total} done, {self.failed} failed", force=True)
        self._refresh(None)

    def eta(self) -> str:
        work = [(v.iteration, v.iterations) for v in self.groups.values()]
        fraction_running = sum(i / max(1, n) for i, n in work)
        finished = self.finished_here + fraction_running
        remaining = self.total - self.done - self.failed
        if finished <= 0 or remaining <= 0:
            return "-"
        per_unit = (time.monotonic() - self.start) / finished
        seconds = per_unit * max(0.0, remaining - fraction_running)
        return time.strftime("%H:%M:%S", time.gmtime(seconds))

    def _table(self) -> Group:
        running = [v for v in self.groups.values() if v.phase != "queued"]
        queued = len(self.groups) - len(running)
        elapsed = time.strftime("%H:%M:%S", time.gmtime(time.monotonic() - self.start))
        summary = Text(f"trials {self.done}/{self.total} done, {self.failed} failed; "
                       f"{len(running)} groups running, {queued} queued; "
                       f"elapsed {elapsed}, ETA {self.eta()}", style="bold")
        table = Table(box=box.SIMPLE_HEAD, pad_edge=False)
        for col, justify in (("group", "left"), ("phase", "left"), ("iteration", "right"),
                             ("env steps/s", "right")):
            table.add_column(col, justify=justify)
        for view in running[:20]:
            rate = f"{view.rate:,.0f}" if view.rate else "-"
            table.add_row(view.label, view.phase, f"{view.iteration}/{view.iterations}", rate)
        return Group(summary, table) if running else Group(summary)

    def _refresh(self, gid: str | None) -> None:
        if self.live is not None:
            self.live.refresh()
        elif gid is not None:
            view = self.groups[gid]
            rate = f", {view.rate:,.0f} env steps/s" if view.rate else ""
            self._line(f"{view.label}: {view.phase} {view.iteration}/{view.iterations}{rate}; "
                       f"{self.done}/{self.total} trials done, ETA {self.eta()}")

    def _line(self, text: str, force: bool = False) -> None:
        if self.live is not None:
            self.live.console.print(text)
            return
        now = time.monotonic()
        if force or now - self.last_line >= 5.0:
            self.last_line = now
            print(text, file=self.stream, flush=True)
