"""qarl-bench: a declarative benchmark suite for robust adversarial reinforcement learning.

This module is the public surface a plugin imports (``docs/plugins.md``)::

    from qarl_bench import hookimpl, AlgorithmComponent, AgentContext, Capabilities, Params

It holds the hook marker, every type of ``qarl_bench.api`` (the contracts between the host and its
components), and the host's entry points ``resolve_file`` (suite file -> Plan), ``run_plan`` (Plan
-> run folder) and ``write_report`` (run folders -> report). The SAC-family kit an algorithm builds
on is ``qarl_bench.sac``; the conformance checks and pytest fixtures are ``qarl_bench.testing``.
Names load on first use, so ``import qarl_bench`` stays light (no torch, no MuJoCo).

Because it re-exports the host's entry points, the facade sits above every layer of the package
(tests/test_layout.py): it is for third parties (``plugins/`` and ``examples/`` import from it), and
the package's own modules, the built-ins among them, import their types from ``qarl_bench.api``,
``hookspecs`` and ``errors``. ``_LAZY`` and the ``TYPE_CHECKING`` block below are one list written
twice (for the import system and for type checkers); a test keeps them equal.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from qarl_bench.version import __version__

_API = (
    "ActionAdversaryDecl", "AdversaryKindComponent", "ObservationAdversaryDecl", "Threat",
    "ThreatContext",
    "Agent", "AgentContext", "AlgorithmComponent", "Axis", "AdversaryDecl", "Budget", "Capabilities",
    "Curriculum", "CurriculumComponent", "CurriculumContext", "EnvFactory", "EnvSpec",
    "EnvironmentComponent", "EnvironmentDecl", "ExecutorComponent", "MetricComponent", "NoParams",
    "Params", "PerturbationDecl", "Policy", "Problems", "ReporterComponent", "TwoPlayerEnv",
    "added_option",
)
_LAZY: dict[str, str] = {
    **{name: "qarl_bench.api" for name in _API},
    "hookimpl": "qarl_bench.hookspecs",
    "UserError": "qarl_bench.errors",
    "SuiteError": "qarl_bench.errors",
    "resolve_file": "qarl_bench.suite.resolve",
    "run_plan": "qarl_bench.run.driver",
    "write_report": "qarl_bench.report",
    "build_registry": "qarl_bench.registry",
}
__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'qarl_bench' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # pragma: no cover - for editors and type checkers
    from qarl_bench.api import (  # noqa: F401
        ActionAdversaryDecl,
        AdversaryDecl,
        AdversaryKindComponent,
        Agent,
        AgentContext,
        AlgorithmComponent,
        Axis,
        Budget,
        Capabilities,
        Curriculum,
        CurriculumComponent,
        CurriculumContext,
        EnvFactory,
        EnvironmentComponent,
        EnvironmentDecl,
        EnvSpec,
        ExecutorComponent,
        MetricComponent,
        NoParams,
        ObservationAdversaryDecl,
        Params,
        PerturbationDecl,
        Policy,
        Problems,
        ReporterComponent,
        Threat,
        ThreatContext,
        TwoPlayerEnv,
        added_option,
    )
    from qarl_bench.errors import SuiteError, UserError  # noqa: F401
    from qarl_bench.hookspecs import hookimpl  # noqa: F401
    from qarl_bench.registry import build_registry  # noqa: F401
    from qarl_bench.report import write_report  # noqa: F401
    from qarl_bench.run.driver import run_plan  # noqa: F401
    from qarl_bench.suite.resolve import resolve_file  # noqa: F401
