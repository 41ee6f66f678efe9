"""The SAC-family kit: soft actor-critic batched over K seeds, and the training loop every SAC-family
algorithm (SAC, RARL, QARL, Force-Curriculum, CAT, MixedNE-LD) shares.

- ``SACParams``: the settings of every player (the QARL paper's defaults); subclass it to add your
  method's fields. It lives in ``sac.params``, without torch, so registering a plugin stays light.
- ``SACFamilyAgent`` / ``TwoPhaseAgent``: an ``Agent`` with K environments and SAC players;
  ``CurriculumAgent``: a ``TwoPhaseAgent`` with one curriculum per seed (QARL, Force-Curriculum);
  ``EpisodePlan``, ``PhaseResult``, ``run_phase``, ``ActionTransform``: the rollouts.
- ``SAC``, ``SACPolicy``, ``ReplayBuffer`` (its rows: ``RowLayout``), the networks; seeding:
  ``numpy_streams`` / ``torch_streams`` and their checkpoint helpers.

Names are imported on first use, so ``from qarl_bench.sac import SACParams`` does not import torch
(``validate``, ``plan`` and ``plugins`` read every algorithm's params and never train).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_WHERE = {
    "CurriculumAgent": "curriculum",
    "EpisodePlan": "agent", "SACFamilyAgent": "agent", "SACPolicy": "agent", "TwoPhaseAgent": "agent",
    "Batch": "buffer", "ReplayBuffer": "buffer", "make_rows": "buffer",
    "RowLayout": "layout",
    "ActionTransform": "engine", "PhaseResult": "engine", "run_phase": "engine",
    "SAC": "learner",
    "SACParams": "params",
    "BatchedLinear": "nets", "BatchedMLP": "nets", "TanhGaussianActor": "nets", "TwinCritic": "nets",
    "KNOWN_TAGS": "seeding", "load_numpy_states": "seeding", "load_torch_states": "seeding",
    "numpy_states": "seeding",
    "numpy_streams": "seeding", "per_seed_randn": "seeding", "stream_seed": "seeding",
    "torch_states": "seeding", "torch_streams": "seeding",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE])


if TYPE_CHECKING:  # for editors and type checkers
    from qarl_bench.sac.agent import EpisodePlan, SACFamilyAgent, SACPolicy, TwoPhaseAgent  # noqa: F401
    from qarl_bench.sac.buffer import Batch, ReplayBuffer, make_rows  # noqa: F401
    from qarl_bench.sac.curriculum import CurriculumAgent  # noqa: F401
    from qarl_bench.sac.engine import ActionTransform, PhaseResult, run_phase  # noqa: F401
    from qarl_bench.sac.layout import RowLayout  # noqa: F401
    from qarl_bench.sac.learner import SAC  # noqa: F401
    from qarl_bench.sac.nets import BatchedLinear, BatchedMLP, TanhGaussianActor, TwinCritic  # noqa: F401
    from qarl_bench.sac.params import SACParams  # noqa: F401
    from qarl_bench.sac.seeding import (  # noqa: F401
        KNOWN_TAGS,
        load_numpy_states,
        load_torch_states,
        numpy_states,
        numpy_streams,
        per_seed_randn,
        stream_seed,
        torch_states,
        torch_streams,
    )
