"""The driver: plan -> store -> trial groups -> executor -> events -> store. The only store writer."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from qarl_bench.registry import default_registry
from qarl_bench.run.manifest import write_manifest
from qarl_bench.run.progress import Progress
from qarl_bench.run.worker import GroupJob, group_id
from qarl_bench.store import RunLock, Store
from qarl_bench.suite.plan import Plan, Trial, group_trials

MAX_AUTO_BATCH = 8


@dataclass
class RunSummary:
    executed: int  # trials handed to a worker in this run
    done: int
    failed: int
    skipped: int  # already complete before this run
    interrupted: bool = False

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 1 if self.failed else 0


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def batch_size(trial: Trial, override: int | None, configurations: int = 1, jobs: int = 1,
               seeds: int = MAX_AUTO_BATCH) -> int:
    """Seeds per process: the suite's or command line's choice; 'auto' keeps every core busy.

    'auto' stacks up to 8 seeds of one configuration (faster per seed than one process each, see
    benchmarks/), but splits them when there are fewer configurations than worker processes.
    """
    registry = default_registry()
    caps = registry.get("algorithm", trial.algorithm).capabilities
    if not caps.seed_batching:
        return 1
    if override is not None:
        return override
    if trial.seed_batch != "auto":
        return int(trial.seed_batch)
    chunks = max(1, -(-jobs // max(1, configurations)))  # ceil(jobs / configurations)
    return max(1, min(MAX_AUTO_BATCH, -(-seeds // chunks)))


def _write_trial_folders(run_dir: Path, job: GroupJob) -> None:
    for t in job.trials:
        folder = run_dir / "trials" / t.id
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "config.json").write_text(json.dumps(t.to_json(), indent=2, sort_keys=True))
        for name in ("checkpoint.pt", "log.txt"):
            link = folder / name
            target = Path("..") / ".." / "groups" / job.id / name
            if link.is_symlink():
                continue
            if link.is_file():  # a folder copied without symlinks (cp -rL): the group's file rules
                link.unlink()
            elif link.exists():  # something else the user put there: leave it
                continue
            link.symlink_to(target)
        (folder / "group.txt").write_text(job.id + "\n")


def run_plan(plan: Plan, run_dir: Path, jobs: int | None = None, executor: str = "local",
             rerun_failed: bool = False, seed_batch: int | None = None,
             live: bool | None = None, live_reporters: tuple[str, ...] = (),
             executor_options: dict | None = None) -> RunSummary:
    """Run or resume a plan into ``run_dir``; ``executor_options`` go to the executor's ``make``."""
    run_dir = Path(run_dir)
    registry = default_registry()
    executor_component = registry.find("executor", executor)
    if executor_component is None:
        from qarl_bench.errors import UserError, did_you_mean

        known = registry.names("executor")
        raise UserError(f"unknown executor {executor!r}{did_you_mean(executor, known)}; "
                        f"known: {', '.join(known)}")
    sinks = []
    for name in live_reporters:
        component = registry.find("reporter", name)
        if component is None or component.live is None:
            from qarl_bench.errors import UserError, did_you_mean

            known = [n for n in registry.names("reporter") if registry.get("reporter", n).live]
            raise UserError(f"no live reporter {name!r}{did_you_mean(name, known)}; "
                            f"known: {', '.join(known) or 'none'}")
        sinks.append(component.live(run_dir))
    with RunLock(run_dir):
        store = Store(run_dir / "results.sqlite")
        try:
            return _run_locked(plan, run_dir, store, jobs or default_jobs(), executor_component,
                               rerun_failed, seed_batch, live, sinks, executor_options or {})
        finally:
            store.close()
            for sink in sinks:
                sink.close()


def _run_locked(plan, run_dir, store, jobs, executor_component, rerun_failed, seed_batch, live,
                sinks=(), executor_options=None):
    write_manifest(run_dir, plan, store)
    store.set_meta("suite", plan.suite)
    store.set_meta("profile", plan.profile)
    store.set_meta("report", plan.trials[0].report)
    store.set_meta("plan_trials", [t.id for t in plan.trials])
    store.add_trials(plan.trials)
    store.reset_interrupted()
    stored = {r["id"]: r for r in store.rows("trials")}
    todo: list[Trial] = []
    skip_training: set[str] = set()
    for t in plan.trials:
        row = stored[t.id]
        config = json.loads(row["config"])
        stale_eval = config.get("evaluation_id") != t.evaluation_id
        if row["status"] == "done" and not stale_eval:
            continue
        if row["status"] == "failed" and not rerun_failed:
            continue
        if stale_eval:
            store.clear_evaluations(t.id)
            with store.transaction() as db:
                db.execute("UPDATE trials SET config=? WHERE id=?",
                           (json.dumps(t.to_json(), sort_keys=True), t.id))
            if row["status"] == "done":
                skip_training.add(t.id)
        todo.append(t)
    skipped = sum(1 for t in plan.trials if t not in todo)
    failed_before = sum(1 for t in plan.trials if stored[t.id]["status"] == "failed"
                        and t not in todo)
    groups: list[list[Trial]] = []
    for key_trials in _by_batch(todo, seed_batch, jobs):
        groups += key_trials
    threads = 1
    jobs_list = []
    for members in groups:
        job = GroupJob(members, run_dir, threads=threads,
                       skip_training=all(t.id in skip_training for t in members),
                       done_points={t.id: store.evaluated_points(t.id) for t in members})
        _write_trial_folders(run_dir, job)
        jobs_list.append(job)
    summary = RunSummary(executed=len(todo), done=0, failed=failed_before, skipped=skipped)
    if not jobs_list:
        return summary
    executor = executor_component.make(jobs, **(executor_options or {}))
    progress = Progress(total=len(plan.trials), done=skipped - failed_before, live=live)
    for job in jobs_list:
        first = job.trials[0]
        seeds = ",".join(str(t.seed) for t in job.trials)
        progress.add_group(job.id, f"{first.env_id} {first.algorithm_label} s{seeds}",
                           first.budget["iterations"])

    by_id = {t.id: t for t in plan.trials}

    def on_event(event: tuple) -> None:
        kind = event[0]
        if kind == "curve":
            _, tid, iteration, counters, metrics = event
            store.add_curve(tid, iteration, counters, metrics)
            for sink in sinks:
                sink.curve(by_id[tid], iteration, counters, metrics)
        elif kind == "truncate":
            store.truncate_curve(event[1], event[2])
        elif kind == "eval":
            store.add_evaluation(event[1], event[2])
        elif kind == "progress":
            progress.update(event[1], event[2])

    with progress:
        for job in jobs_list:
            store.mark_running([t.id for t in job.trials])
        try:
            for job, result in executor.run(jobs_list, on_event):
                for t, counters in zip(job.trials, result.counters, strict=True):
                    store.finish(t.id, result.ok, result.error, counters)
                summary.done += len(job.trials) if result.ok else 0
                summary.failed += 0 if result.ok else len(job.trials)
                progress.group_finished(job.id, len(job.trials), result.ok)
        except KeyboardInterrupt:
            executor.stop()
            store.reset_interrupted()
            summary.interrupted = True
    return summary


def _by_batch(trials: list[Trial], override: int | None, jobs: int) -> list[list[list[Trial]]]:
    by_key: dict[str, list[Trial]] = {}
    for t in trials:
        by_key.setdefault(t.group_key, []).append(t)
    by_size: dict[int, list[Trial]] = {}
    for members in by_key.values():
        size = batch_size(members[0], override, len(by_key), jobs, len(members))
        by_size.setdefault(size, []).extend(members)
    return [group_trials(ts, size) for size, ts in sorted(by_size.items())]


__all__ = ["run_plan", "RunSummary", "default_jobs", "group_id"]
