"""Built-in adversary kinds: force (the default), action (NR-MDP, PR-MDP) and observation."""

from __future__ import annotations

from qarl_bench.hookspecs import hookimpl


@hookimpl
def register_adversary_kinds(registry):
    from qarl_bench.envs.threats import adversary_kinds

    for component in adversary_kinds():
        registry.add_adversary_kind(component)
