"""The settings of a soft actor-critic player, without torch: what ``validate`` and ``plan`` read, and
what every SAC-family algorithm's Params subclass."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveFloat, PositiveInt

from qarl_bench.api import Params, added_option


class SACParams(Params):
    """The soft actor-critic settings of every player (defaults: the QARL paper's)."""

    hidden: tuple[PositiveInt, ...] = Field(
        (256, 256, 256), description="hidden layer widths of the actor and of each critic"
    )
    activation: Literal["relu", "tanh", "elu"] = Field("relu", description="hidden activation")
    actor_lr: PositiveFloat = Field(1e-4, description="Adam learning rate of the actor")
    critic_lr: PositiveFloat = Field(3e-4, description="Adam learning rate of the twin critics")
    temperature_lr: PositiveFloat = Field(3e-4, description="Adam learning rate of log temperature")
    batch_size: PositiveInt = Field(256, description="transitions per gradient step")
    tau: float = Field(0.005, gt=0, le=1, description="Polyak rate of the target critics")
    buffer_size: PositiveInt = Field(
        1_000_000, description="replay capacity per player and seed (allocated: at most the "
        "transitions the trial can store)"
    )
    learning_starts: int = Field(
        3000, ge=1, description="stored transitions before the critics start updating"
    )
    actor_starts: int = Field(
        5000, ge=1, description="stored transitions before the actor and temperature update"
    )
    initial_temperature: PositiveFloat = Field(0.005, description="initial entropy temperature")
    target_entropy: float | None = Field(
        None, description="target entropy of the learned temperature (None: -dim(A))"
    )
    update_every: PositiveInt = Field(
        3, description="env steps of the learning player between gradient updates"
    )
    gradient_steps: PositiveInt = Field(1, description="gradient steps at each update")
    warmup_actions: Literal["policy", "uniform"] = Field(
        "policy", description="how the learning player acts before learning_starts: its "
        "(untrained) stochastic policy, or uniform random actions as SB3 does"
    )
    device: str | None = Field(
        None, description="torch device, e.g. 'cuda' (None: the host's choice for the trial)"
    )
    update: Literal["eager", "fused"] = added_option(
        "eager", "how the gradient step runs: 'eager' (autograd, today's numbers to the bit) or "
        "'fused' (gradients written out without autograd, fp32 only; on CUDA captured as a CUDA "
        "graph, fused without a graph where capture fails; agrees with eager to rounding, so it "
        "changes numbers and enters the trial id)"
    )
    precision: Literal["fp32", "bf16"] | None = Field(
        None, description="bf16 runs the networks under autocast (None: the host's choice)"
    )

    def update_rate(self) -> float:
        """Gradient steps per env step of the learning player."""
        return self.gradient_steps / self.update_every
