"""The host's registry: loads plugins from every source and holds their components by kind and name.

Sources, in order: the built-ins (a fixed tuple of modules, registered through the same hooks a third
party uses), entry points of group ``qarl_bench``, and the ``*.py`` files of local plugin folders
(``./plugins`` of the working directory and every folder in ``QARL_BENCH_PLUGINS``, ``:``-separated).

A third-party plugin that fails (its import raises, it implements an unknown hook, a hook raises,
or it registers a name another source has) is skipped: its components are missing, and the registry
keeps why (``Registry.broken``), which ``plugins`` shows and every other command warns about.

A hook is called with a ``Registrar``, the ``add_*`` methods alone, never with the ``Registry`` itself:
the table is read by the host once every hook has run. ``build_registry`` builds it; the command line
does once per process (``cli.main``), as does each worker process (``run.worker.process_registry``),
and hands it down: the host keeps no global one.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import importlib.util
import os
import re
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pluggy

from qarl_bench import hookspecs
from qarl_bench.api import (
    AdversaryKindComponent,
    AlgorithmComponent,
    CurriculumComponent,
    EnvironmentComponent,
    ExecutorComponent,
    MetricComponent,
    ReporterComponent,
)
from qarl_bench.errors import UserError, did_you_mean

BUILTINS = (
    "qarl_bench.builtins.random_agent",
    "qarl_bench.builtins.adversaries",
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
KINDS = ("algorithm", "environment", "adversary", "curriculum", "metric", "reporter", "executor")


@dataclass(frozen=True)
class Entry:
    kind: str
    name: str
    source: str
    component: Any

    @property
    def description(self) -> str:
        return self.component.description


@dataclass(frozen=True)
class BrokenPlugin:
    """A plugin that could not be loaded or registered: skipped, with why and where."""

    source: str  # distribution and version, module path or file, as in `qarl-bench plugins`
    error: str  # the exception's type name
    message: str
    location: str  # FILE:LINE where the exception was raised (the plugin's own frame if any)
    names: tuple[str, ...] = ()  # "kind name" of components it had registered before failing

    def __str__(self) -> str:
        where = f" ({self.location})" if self.location else ""
        return f"plugin {self.source} is broken and skipped: {self.error}: {self.message}{where}"

    def as_dict(self) -> dict[str, Any]:
        return {"source": self.source, "error": self.error, "message": self.message,
                "location": self.location, "names": list(self.names)}


def _location(exc: BaseException) -> str:
    """FILE:LINE of the innermost frame outside the host and the import machinery."""
    tb = traceback.extract_tb(exc.__traceback__)
    host = str(Path(__file__).parent)
    frames = [f for f in tb if not f.filename.startswith(host) and "importlib" not in f.filename
              and not f.filename.startswith("<frozen")]
    if isinstance(exc, SyntaxError) and exc.filename:
        return f"{exc.filename}:{exc.lineno}"
    frame = frames[-1] if frames else (tb[-1] if tb else None)
    return f"{frame.filename}:{frame.lineno}" if frame else ""


def _broken(source: str, exc: BaseException, names: tuple[str, ...] = ()) -> BrokenPlugin:
    message = str(exc).splitlines()[0] if str(exc) else ""
    return BrokenPlugin(source, type(exc).__name__, message, _location(exc), names)


_DOTTED = r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*"
_REFERENCE = re.compile(rf"(?P<module>{_DOTTED}):(?P<attr>{_DOTTED})")


@dataclass(frozen=True)
class BuildReference:
    """A component's ``build`` given as ``"module:attribute"`` (a class or a function): checked when
    it is registered (well-formed, and the module findable without importing it, so registering stays
    light: ``validate``, ``plan`` and ``plugins`` never import torch), imported by its first call,
    when a trial builds. ``owner`` names the component in the errors (e.g. ``algorithm 'qarl'``)."""

    reference: str
    owner: str

    @classmethod
    def check(cls, reference: str, owner: str) -> BuildReference:
        """The reference, or a one-line ``UserError`` saying what is wrong with it."""
        match = _REFERENCE.fullmatch(reference)
        if match is None:
            raise UserError(f"{owner}: build reference {reference!r} is not 'module:attribute' "
                            "(e.g. 'my_plugin.agent:MyAgent')")
        module = match["module"]
        try:  # imports the parent packages (which should be light), never the module itself
            spec = importlib.util.find_spec(module)
        except (ImportError, ValueError) as exc:
            raise UserError(f"{owner}: build reference {reference!r}: module {module!r} cannot be "
                            f"found ({type(exc).__name__}: {exc})") from None
        if spec is None:
            raise UserError(f"{owner}: build reference {reference!r}: no module {module!r} can be "
                            "found")
        return cls(reference, owner)

    def resolve(self) -> Any:
        """The class or function referred to (its module imported on the first call)."""
        module, _, attr = self.reference.partition(":")
        target: Any = importlib.import_module(module)
        for part in attr.split("."):
            try:
                target = getattr(target, part)
            except AttributeError:
                raise UserError(f"{self.owner}: build reference {self.reference!r}: module "
                                f"{module!r} has no attribute {attr!r}") from None
        return target

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.resolve()(*args, **kwargs)


class Registry:
    """The host's table of components by kind and name. Hooks never see it: each receives a
    ``Registrar`` (``registrar(source)``) that can only add to it."""

    def __init__(self) -> None:
        self._entries: dict[str, dict[str, Entry]] = {kind: {} for kind in KINDS}
        self.broken: list[BrokenPlugin] = []

    def registrar(self, source: str) -> Registrar:
        """What a hook of ``source`` is called with: the ``add_*`` methods, adding as ``source``."""
        return Registrar(self, source)

    def add(self, kind: str, component: Any, source: str = "<host>") -> None:
        """Add ``component`` as ``source``'s; a name the kind already has is a ``UserError`` naming both
        sources, an environment with neither a build nor a backend one too. An algorithm's
        ``"module:Class"`` build is checked now (well formed, its module findable) and imported when a
        trial builds."""
        if kind == "algorithm" and isinstance(component.build, str):
            reference = BuildReference.check(component.build, f"algorithm {component.name!r}")
            component = dataclasses.replace(component, build=reference)
        if kind == "environment" and component.build is None:
            backend = dict(component.defaults).get("component")
            if not backend or backend == component.name:
                raise UserError(
                    f"environment {component.name!r} has no build: give it one, or name the backend "
                    "that builds it in its defaults (e.g. defaults={'component': 'dm_control', ...})")
        name = component.name
        known = self._entries[kind].get(name)
        if known is not None:
            raise UserError(f"{kind} {name!r} is registered twice: by {known.source} and by {source}")
        self._entries[kind][name] = Entry(kind, name, source, component)
        if kind == "adversary":
            from qarl_bench.envs.threats import remember_kind

            remember_kind(component)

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

    def _drop_source(self, source: str) -> tuple[str, ...]:
        dropped = []
        for kind, table in self._entries.items():
            for name in [n for n, e in table.items() if e.source == source]:
                del table[name]
                dropped.append(f"{kind} {name}")
        return tuple(dropped)

    def missing(self, kind: str, name: str) -> str:
        """Why a name may be unknown: '' or '; ' + the broken plugins (the one that had it first)."""
        if not self.broken:
            return ""
        had = [b for b in self.broken if f"{kind} {name}" in b.names]
        shown = had or self.broken
        return "; " + "; ".join(str(b) for b in shown)


ADD_METHODS = ("add_algorithm", "add_environment", "add_adversary_kind", "add_curriculum", "add_metric",
               "add_reporter", "add_executor")


class Registrar:
    """The narrow object a ``register_*(registry)`` hook receives: the ``add_*`` methods and nothing
    else (as llm's ``register``). Reading or removing components is the host's: any other attribute
    raises an ``AttributeError`` that says so."""

    __slots__ = ("_Registrar__registry", "_Registrar__source")

    def __init__(self, registry: Registry, source: str) -> None:
        object.__setattr__(self, "_Registrar__registry", registry)
        object.__setattr__(self, "_Registrar__source", source)

    def add_algorithm(self, component: AlgorithmComponent) -> None:
        self.__registry.add("algorithm", component, self.__source)

    def add_environment(self, component: EnvironmentComponent) -> None:
        self.__registry.add("environment", component, self.__source)

    def add_adversary_kind(self, component: AdversaryKindComponent) -> None:
        self.__registry.add("adversary", component, self.__source)

    def add_curriculum(self, component: CurriculumComponent) -> None:
        self.__registry.add("curriculum", component, self.__source)

    def add_metric(self, component: MetricComponent) -> None:
        self.__registry.add("metric", component, self.__source)

    def add_reporter(self, component: ReporterComponent) -> None:
        self.__registry.add("reporter", component, self.__source)

    def add_executor(self, component: ExecutorComponent) -> None:
        self.__registry.add("executor", component, self.__source)

    def __getattr__(self, name: str) -> Any:
        raise AttributeError(
            f"the registry a hook receives only adds components ({', '.join(ADD_METHODS)}); "
            f"{name!r} is not one of them{did_you_mean(name, list(ADD_METHODS))}: reading or removing "
            "components is the host's")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"the registry a hook receives only adds components; {name!r} cannot be set")

    def __repr__(self) -> str:
        return f"<qarl-bench registrar for {self.__source}>"


@dataclass(frozen=True)
class EnvironmentTarget:
    """What a registered environment component resolves to. ``component``: the name its declarations
    carry (what the host looks up to build); ``builder``: that component; ``validate`` and
    ``max_reward_per_step``: the preset's own, else its backend's."""

    component: str
    builder: EnvironmentComponent
    validate: Any
    max_reward_per_step: Any


def environment_target(registry: Registry, component: EnvironmentComponent,
                       fallback: Registry | None = None) -> EnvironmentTarget:
    """Who builds ``component``'s declarations. A component with ``build=None`` is a preset of the
    backend its defaults name; one with its own ``build`` is built by it, unless that build is the
    named backend's own (the built-in presets: their declarations keep the backend's name, so trial
    ids stay as they are). ``fallback``: where a backend missing from ``registry`` is looked up.
    Raises ``UserError`` when the named backend is not registered."""
    named = dict(component.defaults).get("component", component.name)
    if named == component.name:
        return EnvironmentTarget(component.name, component, component.validate,
                                 component.max_reward_per_step)
    backend = registry.find("environment", named) or (
        fallback.find("environment", named) if fallback is not None else None)
    if component.build is not None and (backend is None or backend.build is not component.build):
        return EnvironmentTarget(component.name, component, component.validate,
                                 component.max_reward_per_step)
    if backend is None:
        raise UserError(f"environment {component.name!r} is a preset of {named!r}, which is not "
                        f"registered{did_you_mean(named, registry.names('environment'))}")
    return EnvironmentTarget(named, backend, component.validate or backend.validate,
                             component.max_reward_per_step or backend.max_reward_per_step)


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
        raise ImportError(f"{path}: cannot be imported as a plugin")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def _unknown_hooks(plugin: Any) -> list[str]:
    """Names of functions marked @hookimpl whose hook the host does not define."""
    marker = f"{hookspecs.hookimpl.project_name}_impl"
    known = {n for n in dir(hookspecs) if n.startswith("register_")}
    out = []
    for attr in dir(plugin):
        try:
            value = getattr(plugin, attr)
        except Exception:  # noqa: S112 - attributes that cannot be read are not hooks
            continue
        if callable(value) and hasattr(value, marker) and attr not in known:
            out.append(attr)
    return out


def make_plugin_manager() -> tuple[pluggy.PluginManager, dict[int, str], list[BrokenPlugin]]:
    """The manager with every source that loads; the ones that fail are returned as broken.

    A built-in that fails to import is the host's own bug: it raises.
    """
    pm = pluggy.PluginManager("qarl_bench")
    pm.add_hookspecs(hookspecs)
    if os.environ.get("QARL_BENCH_TRACE"):
        pm.trace.root.setwriter(lambda msg: print(msg, end="", file=sys.stderr))
        pm.enable_tracing()
    sources: dict[int, str] = {}
    broken: list[BrokenPlugin] = []

    def register(plugin: Any, name: str, source: str) -> None:
        unknown = _unknown_hooks(plugin)
        if unknown:
            where = getattr(getattr(plugin, unknown[0]), "__code__", None)
            location = f"{where.co_filename}:{where.co_firstlineno}" if where else ""
            known = [n for n in dir(hookspecs) if n.startswith("register_")]
            hint = did_you_mean(unknown[0], known)
            broken.append(BrokenPlugin(source, "PluginValidationError",
                                       f"implements an unknown hook {unknown[0]!r}{hint}", location))
            return
        pm.register(plugin, name=name)
        sources[id(plugin)] = source

    for modname in BUILTINS:
        module = importlib.import_module(modname)
        pm.register(module, name=modname)
        sources[id(module)] = modname
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        source = f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else f"entry point {ep.value}"
        try:
            plugin = ep.load()
        except Exception as exc:
            broken.append(_broken(f"{source} (entry point {ep.name} = {ep.value})", exc))
            continue
        if pm.is_registered(plugin):
            continue
        register(plugin, f"entrypoint:{ep.name}", source)
    for folder in _local_plugin_dirs():
        for path in sorted(folder.glob("*.py")):
            if path.name.startswith("_"):
                continue
            try:
                module = _load_file(path)
            except Exception as exc:
                broken.append(_broken(str(path), exc))
                continue
            register(module, f"local:{path}", str(path))
    pm.check_pending()  # every remaining plugin implements only known hooks
    return pm, sources, broken


HOOK_ORDER = (
    "register_adversary_kinds",
    "register_environments",
    "register_curricula",
    "register_algorithms",
    "register_metrics",
    "register_reporters",
    "register_executors",
)


def _call(hook_name: str, source: str, function: Any, registry: Registry) -> None:
    """One hook implementation's call, with ``source``'s registrar. With ``QARL_BENCH_TRACE`` set, a
    line to stderr before it and one after it with what it added (the host calls each implementation
    itself, to know its source, so pluggy's own tracing never sees these calls)."""
    if not os.environ.get("QARL_BENCH_TRACE"):
        function(registry=registry.registrar(source))
        return
    print(f"qarl-bench trace: {hook_name}(registry) -> {source}", file=sys.stderr)
    before = {(e.kind, e.name) for e in registry.entries()}
    function(registry=registry.registrar(source))
    added = [f"{e.kind} {e.name}" for e in registry.entries() if (e.kind, e.name) not in before]
    print(f"qarl-bench trace: {hook_name} <- {source}: {', '.join(added) or 'nothing'}", file=sys.stderr)


def build_registry() -> Registry:
    """Every source's components. A plugin that fails to import or to register is skipped and kept
    in ``registry.broken`` (with the components it had added removed); the built-ins must not fail."""
    pm, sources, broken = make_plugin_manager()
    registry = Registry()
    registry.broken = broken
    failed: set[str] = set()
    builtin = set(BUILTINS)
    for hook_name in HOOK_ORDER:
        for impl in getattr(pm.hook, hook_name).get_hookimpls():  # in registration order: built-ins first
            source = sources.get(id(impl.plugin), impl.plugin_name)
            if source in failed:
                continue
            try:
                _call(hook_name, source, impl.function, registry)
            except Exception as exc:
                if impl.plugin_name in builtin:
                    raise
                failed.add(source)
                registry.broken.append(_broken(source, exc, registry._drop_source(source)))
    return registry


def describe(registry: Registry) -> dict[str, Any]:
    """The registry as plain data (``qarl-bench plugins --json``): components with their source, and
    for algorithms and curricula their params' JSON Schema (and an algorithm's capabilities); then
    the broken plugins with why and where."""
    import dataclasses

    components = []
    for entry in registry.entries():
        row: dict[str, Any] = {"kind": entry.kind, "name": entry.name, "source": entry.source,
                               "description": entry.description}
        component = entry.component
        if entry.kind in ("algorithm", "curriculum", "adversary"):
            row["params"] = component.params.model_json_schema()
        if entry.kind == "algorithm":
            row["capabilities"] = dataclasses.asdict(component.capabilities)
        if entry.kind == "environment":
            row["tags"] = list(component.tags)
        if entry.kind == "metric":
            row["over"] = component.over
        components.append(row)
    return {"components": components, "broken": [b.as_dict() for b in registry.broken]}
