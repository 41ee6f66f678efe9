"""The driver: plan -> store -> trial groups -> executor -> events -> store. The only store writer."""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import json
from dataclasses import dataclass
from pathlib import Path

from qarl_bench.api import (
    MAX_RETRIES,  # noqa: F401 (re-exported)
    STORED_EVENTS,
    CurveEvent,
    DigestEvent,
    EvalEvent,
    Event,
    Executor,
    GroupResult,
    LogEvent,
    ProgressEvent,
    RunOptions,
    TruncateEvent,
)
from qarl_bench.errors import StorageError, is_storage_error
from qarl_bench.registry import Registry, build_registry
from qarl_bench.run.batching import _by_batch, batch_size, default_jobs  # noqa: F401 (re-exported)
from qarl_bench.run.cost import group_parts
from qarl_bench.run.invocations import Invocation
from qarl_bench.run.manifest import write_manifest
from qarl_bench.run.progress import Progress
from qarl_bench.run.worker import GroupJob, group_id, run_group
from qarl_bench.store import RunFolder, Store
from qarl_bench.suite.plan import Plan, Trial


@dataclass
class RunSummary:
    executed: int  # trials handed to a worker in this run
    done: int
    failed: int
    skipped: int  # already complete before this run (done; failed ones are counted in failed)
    interrupted: bool = False

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 130
        return 1 if self.failed else 0


def _write_trial_folders(run_dir: Path, job: GroupJob) -> None:
    run = RunFolder(run_dir)
    for t in job.trials:
        folder = run.trial(t.id)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "config.json").write_text(json.dumps(t.to_json(), indent=2, sort_keys=True))
        for name in run.GROUP_FILES:
            link, target = run.group_link(t.id, job.id, name)
            if link.is_symlink():
                continue
            if link.is_file():  # a folder copied without symlinks (cp -rL): the group's file rules
                link.unlink()
            elif link.exists():  # something else the user put there: leave it
                continue
            link.symlink_to(target)
        run.group_marker(t.id).write_text(job.id + "\n")


def run_plan(plan: Plan, run_dir: Path, options: RunOptions | None = None, *,
             registry: Registry | None = None, **changes) -> RunSummary:
    """Run (or resume) a plan into ``run_dir`` as ``options`` say (``api.RunOptions``; keywords
    change single fields: ``run_plan(plan, out, executor="inline", live=False)``).

    ``timeout`` (seconds per group attempt) overrides the suite's ``budget.timeout``; a worker that dies
    is replaced and its group retried from its last checkpoint ``max_retries`` times. ``registry``: the
    components the plan uses, the one it was resolved with (a script's call without one builds it
    here, from every plugin source). ``calibration``: this host's
    (``qarl_bench.run.cost``), for an ETA that starts from the plan's estimate. ``executor_options``
    go to the executor's ``make`` (the ray executor's address and resources).
    """
    options = dataclasses.replace(options or RunOptions(), **changes)
    run_dir = Path(run_dir)
    if registry is None:
        registry = build_registry()
    executor_component = registry.find("executor", options.executor)
    if executor_component is None:
        from qarl_bench.errors import UserError, did_you_mean

        known = registry.names("executor")
        raise UserError(f"unknown executor {options.executor!r}"
                        f"{did_you_mean(options.executor, known)}; known: {', '.join(known)}")
    sinks = []
    for name in options.live_reporters:
        component = registry.find("reporter", name)
        if component is None or component.live is None:
            from qarl_bench.errors import UserError, did_you_mean

            known = [n for n in registry.names("reporter") if registry.get("reporter", n).live]
            raise UserError(f"no live reporter {name!r}{did_you_mean(name, known)}; "
                            f"known: {', '.join(known) or 'none'}")
        sinks.append(component.live(run_dir))
    try:
        with RunFolder(run_dir).lock():
            store = RunFolder(run_dir).open_store()
            try:
                return _run_locked(plan, run_dir, store, options, executor_component.make, sinks,
                                   registry)
            finally:
                store.close()
                for sink in sinks:
                    sink.close()
    except StorageError:
        _remove_temporaries(run_dir)
        raise
    except Exception as exc:
        if not is_storage_error(exc):
            raise
        _remove_temporaries(run_dir)
        raise StorageError.writing(run_dir, exc) from exc


def _remove_temporaries(run_dir: Path) -> None:
    """What a write that failed half way left behind (the workers are stopped by now)."""
    run = RunFolder(run_dir)
    for tmp in [run.manifest_tmp, *run.checkpoint_temporaries()]:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


def _run_locked(plan: Plan, run_dir: Path, store: Store, options: RunOptions, make_executor,
                sinks=(), registry: Registry | None = None) -> RunSummary:
    """One invocation, recorded in the store's invocations tables (``run.invocations``).
    ``make_executor(jobs, **options.executor_options)`` is the executor component's ``make``."""
    invocation = Invocation(store.db, write_manifest(run_dir, plan, store))
    try:
        summary = _run_invocation(plan, run_dir, store, invocation, options, make_executor, sinks,
                                  registry)
    except BaseException:
        with contextlib.suppress(Exception):  # the store may be what failed: keep the first error
            invocation.end(0, "failed")
        raise
    invocation.end(summary.executed, "interrupted" if summary.interrupted else "finished")
    return summary


def _run_invocation(plan: Plan, run_dir: Path, store: Store, invocation: Invocation,
                    options: RunOptions, make_executor, sinks=(), registry: Registry | None = None
                    ) -> RunSummary:
    jobs = options.jobs or default_jobs()
    timeout, calibration = options.timeout, options.calibration
    store.set_meta("suite", plan.suite)
    store.set_meta("profile", plan.profile)
    store.set_meta("report", plan.trials[0].report.model_dump(mode="json"))
    store.set_meta("plan_trials", [t.id for t in plan.trials])
    store.add_trials(plan.trials)
    store.reset_interrupted()
    stored = store.trial_records()
    todo: list[Trial] = []
    skip_training: set[str] = set()
    for t in plan.trials:
        row = stored[t.id]
        stale_eval = row.evaluation_id != t.evaluation_id
        if row.status == "done" and not stale_eval:
            continue
        if row.status == "failed" and not options.rerun_failed:
            continue
        if stale_eval:
            store.clear_evaluations(t.id)
            store.update_config(t)
            if row.status == "done":
                skip_training.add(t.id)
        todo.append(t)
    left = [t for t in plan.trials if t not in todo]
    failed_before = sum(1 for t in left if stored[t.id].status == "failed")
    skipped = len(left) - failed_before  # complete before this run (a failed trial is not)
    # A group with a checkpoint resumes as it was formed, whatever batch size this run would choose
    # (another --jobs or --seed-batch): its members already done ride along as passengers, trained
    # from the checkpoint (their numbers are the same, batch mates do not change them) but not stored.
    groups, passengers = _checkpointed_groups(run_dir, plan, todo)
    grouped = {t.id for members in groups for t in members}
    for key_trials in _by_batch([t for t in todo if t.id not in grouped], options.seed_batch, jobs,
                                registry):
        groups += key_trials
    threads = 1
    jobs_list = []
    for members in groups:
        job = GroupJob(members, run_dir, threads=threads,
                       skip_training=all(t.id in skip_training for t in members),
                       done_points={t.id: store.evaluated_points(t.id) for t in members},
                       timeout=timeout or members[0].timeout, max_retries=options.max_retries,
                       registry=registry)
        _write_trial_folders(run_dir, job)
        jobs_list.append(job)
    summary = RunSummary(executed=len(todo), done=0, failed=failed_before, skipped=skipped)
    if not jobs_list:
        return summary
    executor = make_executor(jobs, **options.executor_options)
    progress = Progress(total=len(plan.trials), done=skipped, live=options.live, jobs=jobs)
    for job in jobs_list:
        first = job.trials[0]
        seeds = ",".join(str(t.seed) for t in job.trials)
        cost = None if calibration is None else group_parts(job.trials, calibration, registry)
        progress.add_group(job.id, f"{first.env_id} {first.algorithm_label} seeds {seeds}",
                           first.budget.iterations, cost)

    by_id = {t.id: t for t in plan.trials}
    by_group = {job.id: job for job in jobs_list}

    def on_event(event: Event) -> None:
        try:
            store_event(event)
        except Exception as exc:  # raised where the event was sent from: say it is the store
            if is_storage_error(exc):
                raise StorageError.writing(run_dir, exc) from exc
            raise

    def store_event(event: Event) -> None:
        if isinstance(event, STORED_EVENTS) and event.trial_id in passengers:
            return
        if isinstance(event, CurveEvent):
            store.add_curve(event.trial_id, event.iteration, event.counters, event.metrics)
            for sink in sinks:
                sink.curve(by_id[event.trial_id], event.iteration, event.counters, event.metrics)
        elif isinstance(event, DigestEvent):
            store.add_digest(event.trial_id, event.iteration, event.digest)
        elif isinstance(event, TruncateEvent):
            store.truncate_curve(event.trial_id, event.iteration)
        elif isinstance(event, EvalEvent):
            store.add_evaluation(event.trial_id, event.row)
            invocation.touch(event.trial_id, "evaluated")
        elif isinstance(event, ProgressEvent):
            if event.phase == "starting" and event.group_id in by_group:
                store.mark_started([t.id for t in by_group[event.group_id].trials])
            if event.phase == "train" and event.group_id in by_group:
                # an iteration was trained in this invocation (a resumed group resends the curve
                # rows of its checkpoint: those are not training)
                for t in by_group[event.group_id].trials:
                    if t.id not in passengers:
                        invocation.touch(t.id, "trained")
            progress.update(event)
        elif isinstance(event, LogEvent):
            progress.note(event.group_id, event.line)

    with progress:
        for job in jobs_list:
            store.mark_running([t.id for t in job.trials if t.id not in passengers])
        try:
            for job, result in _groups(executor, jobs_list, on_event):
                if result.fatal:  # the run folder cannot be written: no group can go on
                    raise StorageError(result.error)
                if result.ok and result.rows:
                    result = _all_stored(store, job, result, passengers)
                own = [(t, c) for t, c in zip(job.trials, result.counters, strict=True)
                       if t.id not in passengers]
                for t, counters in own:
                    store.finish(t.id, result.ok, result.error, counters)
                summary.done += len(own) if result.ok else 0
                summary.failed += 0 if result.ok else len(own)
                progress.group_finished(job.id, len(own), result.ok)
        except KeyboardInterrupt:
            with _signals_held():  # a second Ctrl-C while the workers stop: still a clean stop
                executor.stop()
                store.reset_interrupted()
            summary.interrupted = True
        except BaseException:
            executor.stop()
            raise
    return summary


def _groups(executor: Executor, jobs: list[GroupJob], on_event):
    """``executor.run(jobs, run_group, on_event)``; an executor of the older two-argument contract
    (``run(jobs, on_event)``, before ``api.Executor``) runs ``run_group`` itself."""
    try:
        legacy = len(inspect.signature(executor.run).parameters) == 2
    except (TypeError, ValueError):  # no signature to read (a builtin): the current contract
        legacy = False
    return executor.run(jobs, on_event) if legacy else executor.run(jobs, run_group, on_event)


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM ignored for the block (main thread only), their handlers restored after;
    one that came meanwhile is dropped: the run is stopping already."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _all_stored(store: Store, job: GroupJob, result: GroupResult,
                passengers: frozenset[str] = frozenset()) -> GroupResult:
    """A group is done only when every row its worker produced is in the store: an executor that
    lost events in transit turns it into a failure that a rerun repairs, never a silent gap."""
    missing = []
    for t, rows in zip(job.trials, result.rows, strict=True):
        if t.id in passengers:
            continue
        iterations = set(range(rows["iterations"])) - store.curve_iterations(t.id)
        points = {tuple(p) for p in rows["evaluations"]} - store.evaluated_points(t.id)
        if iterations or points:
            missing.append(f"seed {t.seed}: {len(iterations)} curve iteration(s), "
                           f"{len(points)} evaluation point(s)")
    if not missing:
        return result
    return GroupResult(False, "results lost on the way to the store (" + "; ".join(missing) +
                       "); run again to complete them", result.counters, result.events, result.rows)


def _checkpointed_groups(run_dir: Path, plan: Plan, todo: list[Trial]
                         ) -> tuple[list[list[Trial]], frozenset[str]]:
    """The groups of earlier runs that hold a checkpoint and an unfinished member, re-formed with all
    their members, and the ids of those members that need nothing (the passengers). A group is
    re-formed only when every member is still in the plan: its id is the digest of its members'."""
    run = RunFolder(run_dir)
    members: dict[str, list[Trial]] = {}
    for t in plan.trials:
        gid = run.group_of(t.id)
        if gid is not None:
            members.setdefault(gid, []).append(t)
    wanted = {t.id for t in todo}
    groups, passengers = [], set()
    for gid, ts in members.items():
        if not wanted & {t.id for t in ts} or group_id(ts) != gid:
            continue
        if not run.checkpoint(gid).is_file():
            continue
        groups.append(sorted(ts, key=lambda t: t.seed))
        passengers |= {t.id for t in ts} - wanted
    return groups, frozenset(passengers)


__all__ = ["run_plan", "RunSummary", "default_jobs", "group_id"]
