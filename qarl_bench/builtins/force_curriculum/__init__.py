"""``force-curriculum``: the force-budget curriculum baseline of QARL (appendix A). RARL whose adversary,
a standard SAC, may only push with a budget F that a curriculum raises from about 0.02 of the force
bound to the whole bound; F, as a share of the bound, is appended to both players' observations.

The curriculum is any registered one over a positive latent T (default: QARL's self-paced Gamma
teacher, whose initial mean is 0.05 and target mean 0.001), mapped to the budget by

    F / Fmax = clip((T_start + T_target - T) / T_start, 0, 1)

so T = 0.05 gives 0.02 and T = 0.001 the full bound. The ``linear`` curriculum read as the latent is
the simpler schedule: F rises linearly from 0.02 to 1 over the first 2/3 of the iterations. Each
iteration draws one T per episode; episode i of the adversary phase and of the protagonist phase both
use T_i, and all (T, discounted protagonist return) pairs go to the seed's curriculum, as in QARL.
Evaluation gives the adversary the whole bound and both players see F / Fmax = 1 (the learning
curve too, unless ``curve_budget: curriculum-mean``). The authors' variants are options:
``stored_action: executed`` (the adversary learns from its clipped action), ``budget_observation:
force`` (F itself is appended) and ``curve_budget: curriculum-mean``.

The agent, and the map ``budget_fraction``, are in ``agent.py``, imported (with torch)
only when a trial trains.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveFloat, model_validator

from qarl_bench.api import AlgorithmComponent, Capabilities, added_option
from qarl_bench.hookspecs import hookimpl
from qarl_bench.sac import SACParams


class ForceCurriculumParams(SACParams):
    """Both players' SAC settings, plus the map from the curriculum's latent to the force budget."""

    latent_start: PositiveFloat = Field(
        0.05, description="latent at which the budget is latent_target / latent_start of the bound "
        "(the curriculum's initial mean)"
    )
    latent_target: PositiveFloat = Field(
        0.001, description="latent at (and below) which the budget is the whole bound (the "
        "curriculum's target mean)"
    )
    force_limit: Literal["clip", "scale"] = Field(
        "clip", description="clip: the adversary's action is clipped to +-F (the paper's); scale: "
        "it is multiplied by F"
    )
    stored_action: Literal["intended", "executed"] = added_option(
        "intended", "the adversary action its replay buffer keeps under force_limit clip: its own "
        "(intended) one, or the one clipped to +-F that the environment executed (the authors' code "
        "clips the action in place before it enters the transition)"
    )
    budget_observation: Literal["fraction", "force"] = added_option(
        "fraction", "the budget appended to both players' observations: F / Fmax in [0, 1], or the "
        "force F itself in the task's units (the authors' code; Fmax is the bound of the "
        "adversary's first dimension)"
    )
    curve_budget: Literal["bound", "curriculum-mean"] = added_option(
        "bound", "the budget of the learning curve's episodes (both players see it; the adversary is "
        "clipped to it): the whole bound, or the budget of the curriculum's mean latent (the "
        "authors' code); the final evaluation always gives the whole bound"
    )

    @model_validator(mode="after")
    def _latents_in_order(self) -> ForceCurriculumParams:
        if self.latent_target >= self.latent_start:
            raise ValueError(f"latent_target ({self.latent_target}) must be below latent_start "
                             f"({self.latent_start})")
        return self


@hookimpl
def register_algorithms(registry):
    registry.add_algorithm(AlgorithmComponent(
        name="force-curriculum",
        description="RARL whose adversary's force budget follows a curriculum from 0.02 of the bound "
        "to all of it",
        params=ForceCurriculumParams,
        build="qarl_bench.builtins.force_curriculum.agent:ForceCurriculumAgent",
        capabilities=Capabilities(needs_adversary=True, scalable_adversary=True, uses_curriculum=True,
                                  default_curriculum="self-paced-gamma", seed_batching=True,
                                  phases_per_iteration=2,
                                  updates_per_env_step=ForceCurriculumParams().update_rate()),
        update_rate=lambda params: params.update_rate(),
    ))
