"""The curricula of QARL and its ablations: ``self-paced-gamma`` (the paper's teacher), ``linear``,
``point`` and ``reduced-sampling``. This module registers them; their implementations lie beside it."""

from __future__ import annotations

from qarl_bench.api import CurriculumComponent
from qarl_bench.builtins.curricula.schedules import LinearParams, LinearSchedule, PointParams, PointTeacher
from qarl_bench.builtins.curricula.self_paced import (
    ReducedSamplingGamma,
    SelfPacedGamma,
    SelfPacedGammaParams,
)
from qarl_bench.hookspecs import hookimpl


class ReducedSamplingParams(SelfPacedGammaParams):
    """The self-paced Gamma teacher's settings; one value is drawn per iteration."""


@hookimpl
def register_curricula(registry):
    registry.add_curriculum(CurriculumComponent(
        name="self-paced-gamma",
        description="self-paced Gamma teacher: KL trust-region steps toward the target while the "
        "discounted return stays above xi (QARL)",
        params=SelfPacedGammaParams,
        build=SelfPacedGamma,
    ))
    registry.add_curriculum(CurriculumComponent(
        name="reduced-sampling",
        description="the self-paced Gamma teacher with one value per iteration for all episodes",
        params=ReducedSamplingParams,
        build=ReducedSamplingGamma,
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
