"""The curricula of QARL and its ablations: ``self-paced-gamma`` (the paper's teacher), ``linear``,
``point`` and ``reduced-sampling``. This module registers them; their implementations lie beside it
(the self-paced ones, which need torch and scipy, are imported when a trial builds one)."""

from __future__ import annotations

from typing import Any

from qarl_bench.api import Curriculum, CurriculumComponent, CurriculumContext
from qarl_bench.builtins.curricula.params import ReducedSamplingParams, SelfPacedGammaParams
from qarl_bench.builtins.curricula.schedules import LinearParams, LinearSchedule, PointParams, PointTeacher
from qarl_bench.hookspecs import hookimpl


def self_paced_gamma(params: SelfPacedGammaParams, ctx: CurriculumContext | None) -> Curriculum:
    from qarl_bench.builtins.curricula.self_paced import SelfPacedGamma

    return SelfPacedGamma(params, ctx)


def reduced_sampling(params: ReducedSamplingParams, ctx: CurriculumContext | None) -> Curriculum:
    from qarl_bench.builtins.curricula.self_paced import ReducedSamplingGamma

    return ReducedSamplingGamma(params, ctx)


@hookimpl
def register_curricula(registry):
    registry.add_curriculum(CurriculumComponent(
        name="self-paced-gamma",
        description="self-paced Gamma teacher: KL trust-region steps toward the target while the "
        "discounted return stays above xi (QARL)",
        params=SelfPacedGammaParams,
        build=self_paced_gamma,
    ))
    registry.add_curriculum(CurriculumComponent(
        name="reduced-sampling",
        description="the self-paced Gamma teacher with one value per iteration for all episodes",
        params=ReducedSamplingParams,
        build=reduced_sampling,
    ))
    registry.add_curriculum(CurriculumComponent(
        name="linear",
        description="linear schedule 0.05 -> 0.001 over the first 2/3 of iterations, then constant",
        params=LinearParams,
        build=LinearSchedule,
    ))
    registry.add_curriculum(CurriculumComponent(
        name="point",
        description="one value from 0.05, lowered by 0.001 after each update whose mean return "
        "exceeds xi",
        params=PointParams,
        build=PointTeacher,
    ))


def __getattr__(name: str) -> Any:  # the self-paced teachers, for who imports them from here
    if name in ("SelfPacedGamma", "ReducedSamplingGamma"):
        from qarl_bench.builtins.curricula import self_paced

        return getattr(self_paced, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
