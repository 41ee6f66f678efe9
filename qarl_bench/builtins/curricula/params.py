"""The self-paced teachers' settings, without torch or scipy (what ``validate`` reads)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveFloat, PositiveInt

from qarl_bench.api import Params, added_option


class SelfPacedGammaParams(Params):
    initial_shape: PositiveFloat = Field(50.0, description="initial Gamma shape k (mean k / rate)")
    target_shape: PositiveFloat = Field(1.0, description="target Gamma shape")
    rate: PositiveFloat = Field(1000.0, description="Gamma rate, fixed")
    epsilon: PositiveFloat = Field(0.5, description="KL trust region between successive updates")
    xi: float = Field(10.0, description="performance threshold on the discounted return")
    buffer_size: PositiveInt = Field(30, description="(value, return) pairs per update (M)")
    target_kl: PositiveFloat = Field(
        0.01, description="the target is reached once KL(current || target) is below this"
    )
    after_target: Literal["snap", "continue"] = added_option(
        "snap", "once the target is reached: snap, the teacher samples from the target and stops "
        "updating; continue, it keeps taking its constrained steps toward the target (the authors' "
        "code, which only drops its bound on the shape there)"
    )


class ReducedSamplingParams(SelfPacedGammaParams):
    """The self-paced Gamma teacher's settings; one value is drawn per iteration."""
