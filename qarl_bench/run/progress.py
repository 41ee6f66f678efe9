"""Progress of a run: a live table on a terminal (rich), plain log lines otherwise.

Given the plan's cost estimate of each group (``qarl_bench.run.cost``), the ETA starts from it and
learns the host's real speed as the groups advance: estimated seconds of work done per second a
worker has been busy, the estimate itself weighing as ``PRIOR_S`` seconds of observation at speed 1.
Without an estimate it extrapolates the fraction of trials done.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from rich import box
from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

if TYPE_CHECKING:
    from qarl_bench.api import ProgressEvent


@dataclass
class GroupView:
    label: str
    iterations: int
    iteration: int = 0
    rate: float | None = None
    phase: str = "queued"
    started: float = field(default_factory=time.monotonic)
    point: int = 0  # evaluation points played, of points
    points: int = 0
    cost: tuple[float, float] | None = None  # estimated seconds: training, final evaluation
    base: int | None = None  # the iteration it started from here (a resumed group starts past 0)

    def estimated_done(self) -> float:
        """Estimated seconds of work this group has done in this run."""
        if self.cost is None or self.base is None:
            return 0.0
        return self.cost[0] * (self.iteration - self.base) / max(1, self.iterations)

    def estimated_left(self) -> float:
        if self.cost is None:
            return 0.0
        return self.cost[0] * (1 - self.iteration / max(1, self.iterations)) + self.cost[1]


PRIOR_S = 60.0


class Progress:
    """Counts trials done / running / failed, shows each running group's env steps/s and an ETA."""

    def __init__(self, total: int, done: int = 0, live: bool | None = None, stream=None,
                 jobs: int = 1):
        self.stream = stream or sys.stderr
        self.jobs = jobs
        self.busy_s = 0.0  # worker seconds of the groups finished here
        self.estimated_s = 0.0  # their estimated seconds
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

    def add_group(self, gid: str, label: str, iterations: int,
                  cost: tuple[float, float] | None = None) -> None:
        self.groups[gid] = GroupView(label, iterations, cost=cost)

    def update(self, event: ProgressEvent) -> None:
        gid = event.group_id
        view = self.groups.get(gid)
        if view is None:
            return
        if view.phase == "queued":
            view.started = time.monotonic()
        changed = event.phase != view.phase
        view.phase = event.phase
        if event.iteration is not None:
            if view.base is None:
                view.base = event.iteration - 1
            view.iteration = event.iteration
        if event.point is not None:
            view.point = event.point
        if event.points is not None:
            view.points = event.points
        if event.env_steps_per_s is not None:
            view.rate = event.env_steps_per_s
        self._refresh(gid, force=changed or bool(view.points and view.point == view.points))

    def note(self, gid: str, text: str) -> None:
        view = self.groups.get(gid)
        self._line(f"{view.label if view else gid}: {text}", force=True)

    def group_finished(self, gid: str, n_trials: int, ok: bool) -> None:
        view = self.groups.pop(gid, None)
        if view is not None and view.cost is not None and view.phase != "queued":
            self.busy_s += time.monotonic() - view.started
            self.estimated_s += view.estimated_done() + (view.cost[1] if ok else 0.0)
        if ok:
            self.done += n_trials
        else:
            self.failed += n_trials
        self.finished_here += n_trials
        label = f"{view.label}: " if view is not None else ""
        self._line(f"{label}{'done' if ok else 'FAILED'}: {n_trials} trial(s); "
                   f"{self.done}/{self.total} done, {self.failed} failed", force=True)
        self._refresh(None)

    def eta(self) -> str:
        if self.groups and all(v.cost is not None for v in self.groups.values()):
            return _clock(self.estimated_eta())
        work = [(v.iteration, v.iterations) for v in self.groups.values()]
        fraction_running = sum(i / max(1, n) for i, n in work)
        finished = self.finished_here + fraction_running
        remaining = self.total - self.done - self.failed
        if finished <= 0 or remaining <= 0:
            return "-"
        per_unit = (time.monotonic() - self.start) / finished
        return _clock(per_unit * max(0.0, remaining - fraction_running))

    def estimated_eta(self) -> float:
        """Seconds left: the groups' estimated work left, scheduled on the workers, at the speed seen."""
        from qarl_bench.run.cost import schedule

        now = time.monotonic()
        running = [v for v in self.groups.values() if v.phase != "queued"]
        done = self.estimated_s + sum(v.estimated_done() for v in running)
        busy = self.busy_s + sum(now - v.started for v in running)
        speed = (done + PRIOR_S) / (busy + PRIOR_S)
        return schedule([v.estimated_left() for v in self.groups.values()], self.jobs) / speed

    def _table(self) -> Group:
        running = [v for v in self.groups.values() if v.phase != "queued"]
        queued = len(self.groups) - len(running)
        elapsed = _clock(time.monotonic() - self.start)
        summary = Text(f"trials {self.done}/{self.total} done, {self.failed} failed; "
                       f"{len(running)} groups running, {queued} queued; "
                       f"elapsed {elapsed}, ETA {self.eta()}", style="bold")
        table = Table(box=box.SIMPLE_HEAD, pad_edge=False)
        for col, justify in (("group", "left"), ("phase", "left"), ("progress", "right"),
                             ("env steps/s", "right")):
            table.add_column(col, justify=justify)
        for view in running[:20]:
            rate = f"{view.rate:,.0f}" if view.rate else "-"
            table.add_row(view.label, view.phase, _step(view), rate)
        return Group(summary, table) if running else Group(summary)

    def _refresh(self, gid: str | None, force: bool = False) -> None:
        if self.live is not None:
            self.live.refresh()
        elif gid is not None:
            view = self.groups[gid]
            rate = f", {view.rate:,.0f} env steps/s" if view.rate and view.phase == "train" else ""
            self._line(f"{view.label}: {view.phase} {_step(view)}{rate}; "
                       f"{self.done}/{self.total} trials done, ETA {self.eta()}", force=force)

    def _line(self, text: str, force: bool = False) -> None:
        if self.live is not None:
            self.live.console.print(text)
            return
        now = time.monotonic()
        if force or now - self.last_line >= 5.0:
            self.last_line = now
            stamp = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime())
            print(f"{stamp} {text}", file=self.stream, flush=True)


def _step(view: GroupView) -> str:
    """'iteration 3/8' while training, 'point 12/45' while evaluating."""
    if view.phase == "evaluate" and view.points:
        return f"point {view.point}/{view.points}"
    return f"iteration {view.iteration}/{view.iterations}"


def _clock(seconds: float) -> str:
    from qarl_bench.run.cost import duration

    return duration(seconds)
