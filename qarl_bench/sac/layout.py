"""Where each field lies in a replay row: ``RowLayout``, the one place that says it (the buffer, the
rollouts and the Ray executor's memory estimate read it). Without torch, so that the driver, which
never trains, can size a group's replay buffers."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RowLayout:
    """Where each field lies in a replay row of a player with ``obs`` observation and ``act`` action
    dimensions: [obs, action, reward, next_obs, done, temperature], ``width`` floats in all."""

    obs: int
    act: int

    @property
    def width(self) -> int:
        return 2 * self.obs + self.act + 3

    @property
    def action(self) -> slice:
        return slice(self.obs, self.obs + self.act)

    @property
    def reward(self) -> int:
        return self.obs + self.act

    @property
    def next_obs(self) -> slice:
        return slice(self.obs + self.act + 1, 2 * self.obs + self.act + 1)

    @property
    def done(self) -> int:
        return 2 * self.obs + self.act + 1

    @property
    def temperature(self) -> int:
        return 2 * self.obs + self.act + 2
