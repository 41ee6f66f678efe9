"""Curricula over one scalar per episode: QARL's self-paced Gamma teacher and its ablations."""

from qarl_bench.curricula.schedules import LinearParams, LinearSchedule, PointParams, PointTeacher
from qarl_bench.curricula.self_paced import (
    ReducedSamplingGamma,
    SelfPacedGamma,
    SelfPacedGammaParams,
)

__all__ = [
    "LinearParams",
    "LinearSchedule",
    "PointParams",
    "PointTeacher",
    "ReducedSamplingGamma",
    "SelfPacedGamma",
    "SelfPacedGammaParams",
]
