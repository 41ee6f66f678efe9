"""What both simulators share: the horizon, the adversary kind, perturbations (evaluation noise
included), the action scale."""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from qarl_bench.api import EnvironmentDecl, EnvSpec, ThreatContext, TwoPlayerEnv
from qarl_bench.envs.perturbation import Perturbations, body_names
from qarl_bench.envs.threats import ForceThreat, make_threat

STD_EPISODES, STD_STEPS, STD_SEED = 5, 1000, 20_261_222
"""Nominal rollouts that measure each observation dimension's standard deviation (``scale: std``):
this many episodes (seeds STD_SEED + i) of at most STD_STEPS steps under uniformly random actions."""

_OBS_STD: dict[tuple[type, str, int], np.ndarray] = {}


def observation_std(cls: type, decl: EnvironmentDecl, horizon: int) -> np.ndarray:
    """Each observation dimension's standard deviation over nominal, adversary-free rollouts of
    ``decl``'s task under uniformly random protagonist actions; measured once per task and process."""
    nominal = decl.model_copy(update={"adversary": None})
    key = (cls, nominal.model_dump_json(), int(horizon))
    if key not in _OBS_STD:
        env = cls(nominal, horizon)
        rng = np.random.default_rng(STD_SEED)
        seen = []
        try:
            for e in range(STD_EPISODES):
                seen.append(env.reset(STD_SEED + e))
                for _ in range(min(env.spec.horizon, STD_STEPS)):
                    action = rng.uniform(-1.0, 1.0, env.spec.protagonist_action_dim)
                    obs, _, terminated, truncated = env.step(action, None)
                    seen.append(obs)
                    if terminated or truncated:
                        break
        finally:
            env.close()
        _OBS_STD[key] = np.std(np.stack(seen), axis=0)
    return _OBS_STD[key]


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
        self.threat = None
        if decl.adversary is not None:
            ctx = ThreatContext(
                model=model, data=data, body_names=tuple(self._bodies), obs_dim=int(obs_dim),
                protagonist_action_dim=len(action_low),
                measure_observation_std=lambda: observation_std(type(self), decl, horizon),
            )
            self.threat = make_threat(decl.adversary, ctx)
        # The force kind's flat indices and bounds (the navigation task's wind reads them).
        self.forces = self.threat.forces if isinstance(self.threat, ForceThreat) else None
        axes = adversary_axes if adversary_axes is not None else (
            self.threat.axes if self.threat else ()
        )
        bounds = tuple(self.threat.bounds) if self.threat else ()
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
            adversary_bounds=bounds if len(bounds) == len(axes) else (),
            adversary_kind=decl.adversary.kind if decl.adversary is not None else None,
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

    def _apply_adversary(self, protagonist_action: np.ndarray,
                         adversary_action: np.ndarray | None) -> np.ndarray:
        """The adversary kind's effect before the simulator steps; the executed protagonist action."""
        if self.threat is None:
            return protagonist_action
        return self.threat.before_step(protagonist_action, adversary_action)

    # --- TwoPlayerEnv -------------------------------------------------------------------------------
    def reset(self, seed: int) -> np.ndarray:
        self._t = 0
        self.data.xfrc_applied[...] = 0.0
        if self.threat is not None:
            self.threat.reset(int(seed))
        obs = self._reset_sim(int(seed))
        self._xfrc_flat = self.data.xfrc_applied.reshape(-1)
        self._xfrc_flat[...] = 0.0
        self.perturbations.reseed(int(seed))
        if isinstance(self.threat, ForceThreat):
            self.threat.rebind(self.data)
        return self.perturbations.observe(obs)

    def step(
        self, protagonist_action: np.ndarray, adversary_action: np.ndarray | None
    ) -> tuple[np.ndarray, float, bool, bool]:
        protagonist_action = self._apply_adversary(protagonist_action, adversary_action)
        protagonist_action = self.perturbations.act(protagonist_action)
        if self._action_affine is not None:
            mid, half = self._action_affine
            protagonist_action = mid + half * protagonist_action
        obs, reward, terminated = self._step_sim(protagonist_action)
        if self.threat is not None:
            obs = self.threat.observation(obs, adversary_action)
        self._t += 1
        return self.perturbations.observe(obs), reward, terminated, self._t >= self.horizon

    def perturb(self, values: Mapping[str, float]) -> None:
        self.perturbations.perturb(values)

    def restore(self) -> None:
        self.perturbations.restore()

    def body_names(self) -> list[str]:
        return self._bodies[1:]
