"""What both simulators share: the horizon, the force adversary, perturbations (evaluation noise
included), the action scale."""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from qarl_bench.api import EnvironmentDecl, EnvSpec, TwoPlayerEnv
from qarl_bench.envs.forces import AdversaryForces
from qarl_bench.envs.perturbation import Perturbations, body_names


class MujocoTwoPlayerEnv(TwoPlayerEnv):
    """A TwoPlayerEnv over one MjModel/MjData; subclasses drive their simulator.

    Subclasses implement ``_reset_sim(seed) -> obs`` and ``_step_sim(action) -> (obs, r, terminated)``
    and call ``_setup`` once their model exists. Protagonist actions in [-1, 1] are mapped affinely
    onto the actuators' control range (the identity where that range is already [-1, 1]).
    """

    options: tuple[str, ...] = ()  # the "option" perturbations this environment understands

    def _setup(
        self,
        decl: EnvironmentDecl,
        horizon: int,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        obs_dim: int,
        action_low: np.ndarray,
        action_high: np.ndarray,
        terminates_early: bool,
        adversary_axes: tuple[str, ...] | None = None,
    ) -> None:
        self.decl = decl
        self.horizon = int(decl.horizon or horizon)
        self.model, self.data = model, data
        self._bodies = body_names(model)
        self.forces = AdversaryForces(decl.adversary, self._bodies) if decl.adversary else None
        axes = adversary_axes if adversary_axes is not None else (
            self.forces.axes if self.forces else ()
        )
        self.perturbations = Perturbations(model, decl.robustness, self._set_option, self.options)
        low, high = np.asarray(action_low, float), np.asarray(action_high, float)
        unit = np.all(low == -1.0) and np.all(high == 1.0)
        self._action_affine = None if unit else ((high + low) / 2, (high - low) / 2)
        self.spec = EnvSpec(
            obs_dim=obs_dim,
            protagonist_action_dim=len(low),
            adversary_action_dim=len(axes),
            horizon=self.horizon,
            gamma=decl.gamma,
            adversary_axes=tuple(axes),
            adversary_bounds=(tuple(float(b) for b in self.forces.scale)
                              if self.forces and self.forces.dim == len(axes) else ()),
            terminates_early=terminates_early,
        )
        self._t = 0
        self._xfrc_flat = data.xfrc_applied.reshape(-1)

    # --- simulator hooks ----------------------------------------------------------------------------
    def _reset_sim(self, seed: int) -> np.ndarray:
        raise NotImplementedError

    def _step_sim(self, action: np.ndarray) -> tuple[np.ndarray, float, bool]:
        raise NotImplementedError

    def _set_option(self, name: str, value: float | None) -> None:
        """Set an "option" perturbation; None restores its nominal value."""
        raise KeyError(name)

    def _apply_adversary(self, adversary_action: np.ndarray | None) -> None:
        if self.forces is not None:
            self.forces.write(self._xfrc_flat, adversary_action)

    # --- TwoPlayerEnv -------------------------------------------------------------------------------
    def reset(self, seed: int) -> np.ndarray:
        self._t = 0
        self.data.xfrc_applied[...] = 0.0
        obs = self._reset_sim(int(seed))
        self._xfrc_flat = self.data.xfrc_applied.reshape(-1)
        self._xfrc_flat[...] = 0.0
        self.perturbations.reseed(int(seed))
        return self.perturbations.observe(obs)

    def step(
        self, protagonist_action: np.ndarray, adversary_action: np.ndarray | None
    ) -> tuple[np.ndarray, float, bool, bool]:
        self._apply_adversary(adversary_action)
        protagonist_action = self.perturbations.act(protagonist_action)
        if self._action_affine is not None:
            mid, half = self._action_affine
            protagonist_action = mid + half * protagonist_action
        obs, reward, terminated = self._step_sim(protagonist_action)
        self._t += 1
        return self.perturbations.observe(obs), reward, terminated, self._t >= self.horizon

    def perturb(self, values: Mapping[str, float]) -> None:
        self.perturbations.perturb(values)

    def restore(self) -> None:
        self.perturbations.restore()

    def body_names(self) -> list[str]:
        return self._bodies[1:]
