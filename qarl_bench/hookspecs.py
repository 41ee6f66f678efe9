"""The hooks a plugin may implement. Each receives a registrar (``registry``: only the ``add_*``
methods of the host's registry) and adds components.

A plugin is any module (or object) with functions marked ``@qarl_bench.hookimpl`` whose names are
below; the host calls every implementation once, at start-up, in no guaranteed order. Names are unique
across all sources: registering a name twice is an error naming both sources.
"""

import pluggy

hookspec = pluggy.HookspecMarker("qarl_bench")
hookimpl = pluggy.HookimplMarker("qarl_bench")


@hookspec
def register_algorithms(registry):
    """Add algorithms: ``registry.add_algorithm(AlgorithmComponent(...))``."""


@hookspec
def register_adversary_kinds(registry):
    """Add adversary kinds (threat models): ``registry.add_adversary_kind(AdversaryKindComponent(...))``."""


@hookspec
def register_environments(registry):
    """Add environment presets and backends: ``registry.add_environment(EnvironmentComponent(...))``."""


@hookspec
def register_curricula(registry):
    """Add curricula: ``registry.add_curriculum(CurriculumComponent(...))``."""


@hookspec
def register_metrics(registry):
    """Add aggregate metrics over per-seed scores: ``registry.add_metric(MetricComponent(...))``."""


@hookspec
def register_reporters(registry):
    """Add report writers: ``registry.add_reporter(ReporterComponent(...))``."""


@hookspec
def register_executors(registry):
    """Add executors that run trial groups: ``registry.add_executor(ExecutorComponent(...))``."""
