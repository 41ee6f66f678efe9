"""The host's registry: loads plugins from every source and holds their components by kind and name.

Sources, in order: the built-ins (a fixed tuple of modules, registered through the same hooks a third
party uses), entry points of group ``qarl_bench``, and the ``*.py`` files of local plugin folders
(``./plugins`` of the working directory and every folder in ``QARL_BENCH_PLUGINS``, ``:``-separated).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import os
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import pluggy

from qarl_bench import hookspecs
from qarl_bench.api import (
    AlgorithmComponent,
    CurriculumComponent,
    EnvironmentComponent,
    ExecutorComponent,
    MetricComponent,
    ReporterComponent,
)
from qarl_bench.errors import UserError

BUILTINS = (
    "qarl_bench.builtins.random_agent",
    "qarl_bench.builtins.environments",
    "qarl_bench.builtins.sac",
    "qarl_bench.builtins.rarl",
    "qarl_bench.builtins.qarl",
    "qarl_bench.builtins.force_curriculum",
    "qarl_bench.builtins.mixedne_ld",
    "qarl_bench.builtins.cat",
    "qarl_bench.builtins.curricula",
    "qarl_bench.builtins.metrics",
    "qarl_bench.builtins.reporters",
    "qarl_bench.builtins.tensorboard",
    "qarl_bench.builtins.wandb_live",
    "qarl_bench.builtins.executors",
)
ENTRY_POINT_GROUP = "qarl_bench"
KINDS = ("algorithm", "environment", "curriculum", "metric", "reporter", "executor")


@dataclass(frozen=True)
class Entry:
    kind: str
    name: str
    source: str
    component: Any

    @property
    def description(self) -> str:
        return self.component.description


class Registry:
    """The narrow object plugins see: ``add_*`` methods, nothing of the host's internals."""

    def __init__(self) -> None:
        self._entries: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
        self._source = "<unknown>"

    def _add(self, kind: str, component: Any) -> None:
        name = component.name
        known = self._entries[kind].get(name)
        if known is not None:
            raise UserError(
                f"{kind} {name!r} is registered twice: by {known.source} and by {self._source}"
            )
        self._entries[kind][name] = Entry(kind, name, self._source, component)

    def add_algorithm(self, component: AlgorithmComponent) -> None:
        self._add("algorithm", component)

    def add_environment(self, component: EnvironmentComponent) -> None:
        self._add("environment", component)

    def add_curriculum(self, component: CurriculumComponent) -> None:
        self._add("curriculum", component)

    def add_metric(self, component: MetricComponent) -> None:
        self._add("metric", component)

    def add_reporter(self, component: ReporterComponent) -> None:
        self._add("reporter", component)

    def add_executor(self, component: ExecutorComponent) -> None:
        self._add("executor", component)

    # --- host side ---------------------------------------------------------------------------------
    def get(self, kind: str, name: str) -> Any:
        return self._entries[kind][name].component

    def find(self, kind: str, name: str) -> Any | None:
        entry = self._entries[kind].get(name)
        return None if entry is None else entry.component

    def names(self, kind: str) -> list[str]:
        return sorted(self._entries[kind])

    def entries(self) -> list[Entry]:
        return [e for kind in KINDS for _, e in sorted(self._entries[kind].items())]


def _local_plugin_dirs() -> list[Path]:
    dirs = [Path.cwd() / "plugins"]
    extra = os.environ.get("QARL_BENCH_PLUGINS", "")
    dirs += [Path(p) for p in extra.split(os.pathsep) if p]
    unique: dict[Path, None] = {}
    for d in dirs:
        if d.is_dir():
            unique.setdefault(d.resolve(), None)
    return list(unique)


def _load_file(path: Path) -> Any:
    name = f"qarl_bench_local_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise UserError(f"{path}: cannot be imported as a plugin")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        raise UserError(f"{path}: plugin failed to import: {type(exc).__name__}: {exc}") from exc
    return module


def make_plugin_manager() -> tuple[pluggy.PluginManager, dict[int, str]]:
    pm = pluggy.PluginManager("qarl_bench")
    pm.add_hookspecs(hookspecs)
    if os.environ.get("QARL_BENCH_TRACE"):
        pm.trace.root.setwriter(lambda msg: print(msg, end="", file=sys.stderr))
        pm.enable_tracing()
    sources: dict[int, str] = {}
    for modname in BUILTINS:
        module = importlib.import_module(modname)
        pm.register(module, name=modname)
        sources[id(module)] = modname
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            plugin = ep.load()
        except Exception as exc:
            dist = ep.dist.name if ep.dist else ep.value
            raise UserError(f"plugin {ep.name!r} from {dist} failed to load: {exc}") from exc
        if pm.is_registered(plugin):
            continue
        pm.register(plugin, name=f"entrypoint:{ep.name}")
        sources[id(plugin)] = (
            f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else f"entry point {ep.value}"
        )
    for folder in _local_plugin_dirs():
        for path in sorted(folder.glob("*.py")):
            if path.name.startswith("_"):
                continue
            module = _load_file(path)
            pm.register(module, name=f"local:{path}")
            sources[id(module)] = str(path)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise UserError(f"plugin {exc.plugin!r} implements an unknown hook: {exc}") from exc
    return pm, sources


def _call(hook_name: str, source: str, function: Any, registry: Registry) -> None:
    """One hook implementation's call. With ``QARL_BENCH_TRACE`` set, a line to stderr before it and
    one after it with what it added (the host calls each implementation itself, to know its source,
    so pluggy's own tracing never sees these calls)."""
    if not os.environ.get("QARL_BENCH_TRACE"):
        function(registry=registry)
        return
    print(f"qarl-bench trace: {hook_name}(registry) -> {source}", file=sys.stderr)
    before = {(e.kind, e.name) for e in registry.entries()}
    function(registry=registry)
    added = [f"{e.kind} {e.name}" for e in registry.entries() if (e.kind, e.name) not in before]
    print(f"qarl-bench trace: {hook_name} <- {source}: {', '.join(added) or 'nothing'}", file=sys.stderr)


def build_registry() -> Registry:
    pm, sources = make_plugin_manager()
    registry = Registry()
    for hook_name in (
        "register_environments",
        "register_curricula",
        "register_algorithms",
        "register_metrics",
        "register_reporters",
        "register_executors",
    ):
        for impl in reversed(getattr(pm.hook, hook_name).get_hookimpls()):
            registry._source = sources.get(id(impl.plugin), impl.plugin_name)
            _call(hook_name, registry._source, impl.function, registry)
    registry._source = "<host>"
    return registry


@cache
def default_registry() -> Registry:
    """The process-wide registry (built once; tests build their own with ``build_registry``)."""
    return build_registry()
