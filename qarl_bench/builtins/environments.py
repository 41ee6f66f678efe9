"""Built-in environments: the dm_control and gymnasium backends and the paper's task presets."""

from __future__ import annotations

from qarl_bench.hookspecs import hookimpl


@hookimpl
def register_environments(registry):
    from qarl_bench.envs.components import environment_components

    for component in environment_components():
        registry.add_environment(component)
