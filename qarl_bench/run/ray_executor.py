"""The ``ray`` executor: each trial group is a Ray task with declared resources and bounded retries.

``--address`` (or ``RAY_ADDRESS``) joins a running cluster; without one ``ray.init`` starts a local
cluster of ``--jobs`` CPUs. Each group asks Ray for what it uses (``group_resources``): its torch
threads as CPUs, a GPU when its device is ``cuda``, and memory from the measured estimate
``group_memory``; ``--ray-cpus``, ``--ray-gpus`` and ``--ray-memory`` override them.

Storage: workers train in the run folder itself (checkpoints, logs), which on a multi-node cluster
must be one shared file system mounted at the same path everywhere. That is checked, not assumed:
the driver writes a token file into the run folder, and a task that cannot read it fails its group at
once with a message that says so (docs/cluster.md says why checkpoints do not travel through Ray's
object store).

Failures: a worker process or node that dies mid-group is retried by Ray up to ``max_retries`` times;
the retry resumes from the group's last checkpoint (``run_group`` does), and the driver truncates the
curve rows past it. After the retries the group is stored failed with the reason; the rest goes on.
A group's attempt that runs past its timeout (``--timeout``, ``budget.timeout``, counted from the
attempt's start on its worker) is cancelled and stored failed, not retried. Only the driver writes
the store. The events (curve rows, evaluations, progress) travel through one Ray queue actor; if it
dies (killed, or its node's OOM killer), the run goes on: every attempt then returns all the rows it
emitted with its result, and the driver stores them from there. A task of a dead driver dies with
its job (Ray ends a finished job's workers); until it does, it cannot reach the store, and a new
driver's token makes it stop at its next iteration, so that only the new driver's attempt writes the
group's checkpoint.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import sys
import time
import traceback
import uuid
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from qarl_bench.api import STORED_EVENTS, GroupResult, LogEvent, OnEvent, ProgressEvent, Work
from qarl_bench.errors import UserError
from qarl_bench.store import RunFolder

if TYPE_CHECKING:
    from qarl_bench.api import Event, GroupJob

TOKEN = ".ray-driver"  # in the run folder: which driver owns it now
DEFAULT_MAX_RETRIES = 2

# From benchmarks/memory_group.py (docs/cluster.md): a worker process with torch, MuJoCo and one
# seed's environments and networks peaks at 640-660 MiB besides its replay buffers, each further
# seed adds 20 MiB built and about 45 MiB while training (the README's paper memory run); the
# replay buffers count twice, because writing or loading a checkpoint holds a copy of them.
PROCESS_MIB = 800
SEED_MIB = 50
REPLAY_COPIES = 2


@dataclasses.dataclass(frozen=True)
class RayOptions:
    """What the command line says about the cluster and each group's resources (None: derived)."""

    address: str | None = None
    cpus: float | None = None
    gpus: float | None = None
    memory: int | None = None  # bytes per group
    max_retries: int = DEFAULT_MAX_RETRIES


def _ray():
    try:
        import ray
        from ray.util.queue import Empty, Queue
    except ImportError:
        raise UserError("executor 'ray' needs Ray: pip install 'qarl-bench[ray]'") from None
    return ray, Queue, Empty


def replay_bytes(job: GroupJob) -> int:
    """Bytes of the group's replay buffers when full: players x seeds x capacity x row (fp32).
    ``job``: as the driver made it, with its registry."""
    from qarl_bench.sac.layout import RowLayout

    registry = job.registry
    first = job.trials[0]
    algorithm = registry.get("algorithm", first.algorithm)
    size = getattr(algorithm.params.model_validate(first.params), "buffer_size", None)
    if size is None:
        return 0
    horizon = first.horizon
    capacity = min(size, first.budget.iterations * first.budget.episodes_per_phase * horizon)
    spec = _spec(first, horizon, registry)
    obs = spec.obs_dim + 1  # the curriculum value some algorithms append to the observation
    players = [spec.protagonist_action_dim]
    if algorithm.capabilities.needs_adversary:
        players.append(spec.adversary_action_dim)
    return sum(len(job.trials) * capacity * RowLayout(obs, act).width * 4 for act in players)


_specs: dict[str, Any] = {}


def _spec(trial, horizon: int, registry):
    key = trial.environment.model_dump_json() + f"/{horizon}"
    if key not in _specs:
        component = registry.get("environment", trial.environment.component)
        env = component.build(trial.environment, horizon)
        _specs[key] = env.spec
        env.close()
    return _specs[key]


def group_memory(job: GroupJob) -> int:
    """The memory a group's worker process needs at its peak (bytes), from the measured figures."""
    return int((PROCESS_MIB + SEED_MIB * (len(job.trials) - 1)) * 2**20
               + REPLAY_COPIES * replay_bytes(job))


def group_resources(job: GroupJob, options: RayOptions) -> dict[str, Any]:
    """The Ray task options of one group: CPUs, GPUs, memory and retries."""
    cuda = job.trials[0].device.startswith("cuda")
    return {
        "num_cpus": options.cpus if options.cpus is not None else max(1, job.threads),
        "num_gpus": options.gpus if options.gpus is not None else (1 if cuda else 0),
        "memory": options.memory if options.memory is not None else group_memory(job),
        "max_retries": job.max_retries,  # the run's --max-retries
        "retry_exceptions": False,  # a group's own exceptions are its result, never retried
    }


_failed = GroupResult.failure


def _run_folder_problem(run_dir: Path, token: str) -> str | None:
    try:
        found = (run_dir / TOKEN).read_text()
    except OSError:
        return (f"node {socket.gethostname()} cannot see the run folder {run_dir} (no {TOKEN} in "
                "it): the ray executor trains in the run folder, which must be on a file system "
                "shared by every node at the same path (docs/cluster.md)")
    if found.split()[0] != token:
        return f"a newer driver owns the run folder {run_dir} ({found.strip()}); this task is stale"
    return None


class StaleTask(RuntimeError):
    pass


@dataclasses.dataclass(frozen=True)
class _Started:
    """An attempt began on a Ray worker (the executor's own event: the driver sees a ProgressEvent)."""

    group_id: str
    host: str
    pid: int


def _group_task(job: GroupJob, work: Work, events, token: str) -> GroupResult:
    """A group on a Ray worker: check the run folder, say where it runs, train, evaluate."""
    problem = _run_folder_problem(job.run_dir, token)
    if problem is not None:
        return _failed(job, problem)
    host, pid = socket.gethostname(), os.getpid()
    job.folder.mkdir(parents=True, exist_ok=True)
    with open(job.folder / RunFolder.LOG, "a") as log:
        log.write(f"ray worker on {host}, pid {pid}\n")
    sent: list[Event] = []  # what this attempt emitted, for the result if the queue dies
    queue_alive = [True]

    def put(event: Event | _Started) -> None:
        if isinstance(event, REPLAYED):
            sent.append(event)
        if queue_alive[0]:
            try:
                events.put(event)
            except Exception:  # noqa: BLE001 - the queue's actor died (killed, its node's OOM killer)
                queue_alive[0] = False

    put(_Started(job.id, host, pid))

    def emit(event: Event) -> None:
        if isinstance(event, ProgressEvent) and event.phase == "train":
            stale = _run_folder_problem(job.run_dir, token)  # once per iteration, after its checkpoint
            if stale is not None:
                raise StaleTask(stale)
        put(event)

    result = work(job, emit)
    if not queue_alive[0]:
        result.replay = sent
    return result


# The events that write the store, and the log lines, in the order they were emitted (replayed whole:
# every one of them is idempotent as a sequence, so those the driver had already received do no harm).
REPLAYED = (*STORED_EVENTS, LogEvent)


class RayExecutor:
    def __init__(self, jobs: int, options: RayOptions | None = None):
        self.jobs = max(1, jobs)
        self.options = options or RayOptions()
        self.refs: list = []
        self.started = False

    def _connect(self, ray) -> None:
        if ray.is_initialized():
            return
        address = self.options.address or os.environ.get("RAY_ADDRESS")
        # "local": a new local cluster, never one that an earlier `ray start` left on this machine
        kwargs: dict[str, Any] = ({"address": address} if address
                                  else {"address": "local", "num_cpus": self.jobs})
        try:
            ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
        except ConnectionError as exc:
            raise UserError(f"cannot join the Ray cluster at {address}: {exc}") from None
        self.started = True

    def run(self, jobs: Sequence[GroupJob], work: Work, on_event: OnEvent
            ) -> Iterator[tuple[GroupJob, GroupResult]]:
        ray, Queue, Empty = _ray()
        jobs = [dataclasses.replace(job, run_dir=Path(job.run_dir).resolve()) for job in jobs]
        token = uuid.uuid4().hex
        for run_dir in {job.run_dir for job in jobs}:
            (run_dir / TOKEN).write_text(f"{token} pid {os.getpid()} on {socket.gethostname()}\n")
        resources = [group_resources(job, self.options) for job in jobs]
        self._connect(ray)
        self._warn_unfit(ray, resources)
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=True)
        events = Queue(actor_options={"num_cpus": 0, "scheduling_strategy": here})
        task = ray.remote(_group_task)
        pending = {task.options(name=f"qarl-bench-group-{job.id}", **res).remote(job, work, events,
                                                                                 token): job
                   for job, res in zip(jobs, resources, strict=True)}
        self.refs = list(pending)
        starts: dict[str, list[str]] = {}
        started_at: dict[str, float] = {}  # the current attempt's start (its timeout counts from it)

        def forward(event: Event | _Started) -> None:
            if not isinstance(event, _Started):
                on_event(event)
                return
            where = starts.setdefault(event.group_id, [])
            where.append(f"{event.host} pid {event.pid}")
            started_at[event.group_id] = time.monotonic()
            phase = "starting" if len(where) == 1 else f"retry {len(where) - 1} on {event.host}"
            on_event(ProgressEvent(event.group_id, phase))

        queue_alive = [True]

        def drain() -> None:
            while queue_alive[0]:
                try:
                    batch = events.get_nowait_batch(max(1, events.qsize()))
                except Empty:
                    return
                except Exception as exc:  # noqa: BLE001 - its actor died: the results carry the rows
                    queue_alive[0] = False
                    print(f"qarl-bench: the Ray events queue died ({type(exc).__name__}); the groups "
                          "go on, their rows now come with their results (no progress until each "
                          "ends; a timeout counts from the last start seen)", file=sys.stderr)
                    return
                for event in batch:
                    forward(event)

        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
                drain()
                for ref in done:
                    job = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:  # noqa: BLE001 - every way a task ends is a result
                        result = _failed(job, self._reason(exc, starts.get(job.id, []), job.max_retries))
                    drain()
                    for event in result.replay:  # the queue died under it: its rows, all of them
                        on_event(event)
                    yield job, result
                yield from self._expire(ray, pending, started_at, starts)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
            try:
                drain()
            finally:
                with contextlib.suppress(Exception):  # a queue whose actor died is gone already
                    events.shutdown()
                self.refs = []
                if self.started:
                    ray.shutdown()
                    self.started = False

    @staticmethod
    def _expire(ray, pending: dict, started_at: dict[str, float], starts: dict[str, list[str]]
                ) -> Iterator[tuple[GroupJob, GroupResult]]:
        """Stop (force-cancel, never retried) every group whose attempt ran past its timeout, counted
        from the attempt's start on its worker as the local executor counts it."""
        now = time.monotonic()
        for ref, job in list(pending.items()):
            began = started_at.get(job.id)
            if job.timeout and began is not None and now - began > job.timeout:
                ray.cancel(ref, force=True)
                del pending[ref]
                where = starts[job.id][-1]
                yield job, _failed(job, f"the group ran past its timeout of {job.timeout:g} s and was "
                                        f"stopped (ray worker on {where})")

    def _reason(self, exc: Exception, starts: list[str], max_retries: int) -> str:
        name = type(exc).__name__
        if name in ("WorkerCrashedError", "NodeDiedError", "OutOfMemoryError", "ObjectLostError",
                    "OwnerDiedError", "LocalRayletDiedError"):
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else name
            return (f"the Ray worker running this group died {len(starts)} time(s) "
                    f"(max_retries {max_retries}; ran on {', '.join(starts) or '?'}): "
                    f"{name}: {first}")
        return "".join(traceback.format_exception(exc))

    @staticmethod
    def _warn_unfit(ray, resources: list[dict[str, Any]]) -> None:
        nodes = [n.get("Resources", {}) for n in ray.nodes() if n.get("Alive")]
        for res in resources:
            need = {"CPU": res["num_cpus"], "GPU": res["num_gpus"], "memory": res["memory"]}
            if not any(all(node.get(k, 0) >= v for k, v in need.items() if v) for node in nodes):
                print(f"qarl-bench: warning: no node of the Ray cluster has {res['num_cpus']} CPU, "
                      f"{res['num_gpus']} GPU and {res['memory'] / 2**30:.1f} GiB of memory for "
                      "a trial group; it waits for one (an autoscaler may add it; --ray-cpus, "
                      "--ray-gpus, --ray-memory override the request)", file=sys.stderr)
                return

    def stop(self) -> None:
        ray, _, _ = _ray()
        if ray.is_initialized():
            for ref in self.refs:
                ray.cancel(ref, force=True)
        self.refs = []
