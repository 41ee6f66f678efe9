"""Training rollouts shared by every SAC-family algorithm (SAC, RARL, QARL and the baselines).

One *phase* resets all K environments, then runs exactly ``episodes * horizon`` env steps in each.
An episode that terminates early is reset with a fresh seed and the phase goes on, so the K seeds
stay in lockstep (one batched policy call per step serves all of them) and the budget is exact. The
last episode is cut at the phase's end if it has not finished; it is bootstrapped like a time-limit
truncation and left out of the reported episodes.

Exactly one player learns in a phase: its transitions are stored and its gradient steps run every
``update_every`` of its env steps. The other player is frozen and acts stochastically; its
transitions are not stored. The adversary's reward is -r.

Per-episode values (QARL's temperature, Force-Curriculum's force budget) are laid out as (K, n):
an episode that starts at step t of the phase uses column ``min(t // horizon, n - 1)``, so without
early terminations episode i uses value i.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import torch

from qarl_bench.api import TwoPlayerEnv
from qarl_bench.sac.layout import RowLayout
from qarl_bench.sac.learner import SAC


class ActionTransform(Protocol):
    """What an algorithm passes as ``run_phase(..., transform=...)`` to change executed actions.

    When: once per environment step of a training phase that was given it (``SACFamilyAgent.phase``
    passes it through), after both players have chosen their actions and before the K environments
    step. Never in evaluation: the learning curve, the final evaluation, the best response and
    ``render`` play the host's ``Policy`` objects through ``run_episodes``, which knows no transform
    (an algorithm whose evaluated behaviour includes it must build that into its ``protagonist()``).

    Arguments: ``obs`` (K, O) float32 on the players' device, the observation both players acted on
    (O = obs_dim, plus 1 where the phase appends per-episode ``values``); ``protagonist_action``
    (K, A) and ``adversary_action`` (K, B) or None (a phase without adversary), the players' actions
    in [-1, 1] (uniform warm-up actions where the learner is warming up), tensors on the device;
    ``slot`` (K,) int64 numpy, each environment's episode index within the phase (the column of its
    per-episode ``values``/``adversary_scale``).

    Returns ``(executed protagonist action (K, A), executed adversary action (K, B) or None)``,
    tensors on the device. The executed adversary action is then multiplied by ``adversary_scale``
    and handed to ``TwoPlayerEnv.step``, where the environment's adversary kind applies it (a force,
    an NR-/PR-MDP action, an observation perturbation: docs/threat-models.md). The learner's stored
    action stays the one it chose unless ``store_executed=True``. Return new tensors; the inputs are
    the players' own and must not be modified in place.
    """

    def __call__(
        self,
        obs: torch.Tensor,
        protagonist_action: torch.Tensor,
        adversary_action: torch.Tensor | None,
        slot: np.ndarray,
    ) -> tuple[torch.Tensor, torch.Tensor | None]: ...


def upload(array: np.ndarray, device: torch.device) -> torch.Tensor:
    """Host to device: the one upward transfer of a training step (a view of ``array`` on the CPU)."""
    return torch.from_numpy(array).to(device)


def download(tensor: torch.Tensor) -> np.ndarray:
    """Device to host: the one downward transfer of a training step."""
    return tensor.cpu().numpy()


@dataclass
class PhaseResult:
    """Per seed, the episodes that finished inside the phase."""

    values: list[list[float]] = field(default_factory=list)  # the episode's value (nan: none)
    returns: list[list[float]] = field(default_factory=list)  # undiscounted protagonist return
    discounted: list[list[float]] = field(default_factory=list)  # discounted protagonist return
    env_steps: int = 0  # per environment

    def mean_return(self, seed: int) -> float:
        r = self.returns[seed]
        return float(np.mean(r)) if r else float("nan")

    def pairs(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(values, discounted returns) of a seed's finished episodes, for its curriculum."""
        return np.asarray(self.values[seed]), np.asarray(self.discounted[seed])


def _per_episode(x: float | np.ndarray | None, k: int, n: int) -> np.ndarray | None:
    if x is None:
        return None
    x = np.asarray(x, dtype=np.float64)
    return np.broadcast_to(x, (k, n)) if x.ndim == 0 else x.reshape(k, n)


def run_phase(
    envs: Sequence[TwoPlayerEnv],
    *,
    protagonist: SAC,
    adversary: SAC | None,
    learner: Literal["protagonist", "adversary"],
    episodes: int,
    episode_rngs: Sequence[np.random.Generator],
    values: np.ndarray | None = None,
    temperatures: np.ndarray | None = None,
    adversary_scale: float | np.ndarray = 1.0,
    transform: ActionTransform | None = None,
    on_episode: Callable[[int, float, float, float], None] | None = None,
    store_executed: bool = False,
) -> PhaseResult:
    """Run one phase of ``episodes * horizon`` steps in each of the K environments.

    values: (K, episodes) appended to both players' observations (None: nothing appended).
    temperatures: (K, episodes) stored with the learner's transitions (its per-transition
    temperature when it does not learn its own; None: 0). adversary_scale: a number or
    (K, episodes) multiplying the adversary's action before the environment scales it to its bound.
    on_episode(seed index, value, return, discounted return) is called for each finished episode.
    store_executed: the learner's transitions keep its action as ``transform`` changed it, instead of
    the action it chose.
    """
    k, spec = len(envs), envs[0].spec
    horizon, gamma, steps = spec.horizon, spec.gamma, episodes * spec.horizon
    learning = protagonist if learner == "protagonist" else adversary
    if learning is None:
        raise ValueError("the adversary cannot learn in a phase without an adversary")
    values = _per_episode(values, k, episodes)
    temperatures = _per_episode(0.0 if temperatures is None else temperatures, k, episodes)
    scale = _per_episode(adversary_scale, k, episodes)
    expected_obs = spec.obs_dim + (0 if values is None else 1)
    for player in (protagonist, adversary):
        if player is not None and player.obs_dim != expected_obs:
            raise ValueError(f"{player.role} expects obs of {player.obs_dim}, not {expected_obs}")

    device = protagonist.device
    noise_p = protagonist.action_noise(steps)
    noise_a = adversary.action_noise(steps) if adversary is not None else None
    uniform_warmup = learning.params.warmup_actions == "uniform"
    sign = 1.0 if learner == "protagonist" else -1.0
    result = PhaseResult([[] for _ in envs], [[] for _ in envs], [[] for _ in envs], steps)

    # The hot loop: K environments in lockstep, one batched policy call per player, the
    # transitions assembled in place in one row array, and one transfer each way per step for the
    # whole group: the actions down, and up one staged array holding this step's transitions and
    # the next step's observations (the transitions are stored once the resets have given those).
    # Per-episode quantities change only at resets, so they are looked up only then.
    obs_dim, own_dim = spec.obs_dim, learning.act_dim
    layout = RowLayout(expected_obs, own_dim)
    row_dim, at_reward, at_done, at_temperature = (layout.width, layout.reward, layout.done,
                                                   layout.temperature)
    rows = np.zeros((k, row_dim), dtype=np.float32)
    x = np.zeros((k, expected_obs), dtype=np.float32)  # the players' observation (and value)
    stage = np.zeros(k * (row_dim + expected_obs), dtype=np.float32)
    staged_rows = stage[: k * row_dim].reshape(k, row_dim)
    staged_x = stage[k * row_dim :].reshape(k, expected_obs)
    nx = rows[:, layout.next_obs]
    powers = gamma ** np.arange(steps + 1)  # gamma**t for the discounted returns
    slot = np.zeros(k, dtype=np.int64)
    value = None if values is None else values[:, 0].copy()
    factor = scale[:, 0][:, None].copy()  # adversary_scale of each seed's episode
    rows[:, at_temperature] = temperatures[:, 0]
    obs = np.stack([env.reset(int(rng.integers(2**31))) for env, rng in zip(envs, episode_rngs,
                                                                            strict=True)])
    ep_return, ep_discounted, ep_t = np.zeros(k), np.zeros(k), np.zeros(k, dtype=np.int64)
    reward = np.empty(k)
    ended = np.zeros(k, dtype=bool)
    x[:, :obs_dim] = obs
    if value is not None:
        x[:, obs_dim] = value
    x_t = upload(x, device)
    for t in range(steps):
        rows[:, :expected_obs] = x
        warm = uniform_warmup and learning.warming_up()
        a_p = protagonist.act(x_t, noise_p[:, t])
        if warm and learning is protagonist:
            a_p = torch.erf(noise_p[:, t] / math.sqrt(2.0))  # uniform on (-1, 1)
        a_a = None
        if adversary is not None:
            a_a = adversary.act(x_t, noise_a[:, t])
            if warm and learning is adversary:
                a_a = torch.erf(noise_a[:, t] / math.sqrt(2.0))
        own = a_p if learning is protagonist else a_a
        e_p, e_a = (a_p, a_a) if transform is None else transform(x_t, a_p, a_a, slot)
        if store_executed:
            own = e_p if learning is protagonist else e_a
        host = download(torch.cat([own, e_p] + ([] if e_a is None else [e_a]), dim=1))
        rows[:, layout.action] = host[:, :own_dim]
        executed = host[:, own_dim:].astype(np.float64)
        e_p_np = executed[:, : e_p.shape[1]]
        e_a_np = None
        if e_a is not None:
            e_a_np = executed[:, e_p.shape[1] :]
            e_a_np *= factor

        next_obs = np.empty_like(obs)
        for i, env in enumerate(envs):
            o, r, term, trunc = env.step(e_p_np[i], None if e_a_np is None else e_a_np[i])
            next_obs[i], reward[i], rows[i, at_done], ended[i] = o, r, term, term or trunc
        rows[:, at_reward] = sign * reward
        nx[:, :obs_dim] = next_obs
        if value is not None:
            nx[:, obs_dim] = value
        staged_rows[:] = rows

        ep_return += reward
        ep_discounted += powers[ep_t] * reward
        ep_t += 1
        obs = next_obs
        for i in np.flatnonzero(ended):
            v = float("nan") if value is None else float(value[i])
            result.values[i].append(v)
            result.returns[i].append(float(ep_return[i]))
            result.discounted[i].append(float(ep_discounted[i]))
            if on_episode is not None:
                on_episode(int(i), v, float(ep_return[i]), float(ep_discounted[i]))
            if t + 1 < steps:
                obs[i] = envs[i].reset(int(episode_rngs[i].integers(2**31)))
                slot[i] = n = min((t + 1) // horizon, episodes - 1)
                if value is not None:
                    value[i] = values[i, n]
                factor[i] = scale[i, n]
                rows[i, at_temperature] = temperatures[i, n]
                ep_return[i] = ep_discounted[i] = 0.0
                ep_t[i] = 0
        if t + 1 == steps:
            learning.observe(upload(staged_rows, device))
            break
        x[:, :obs_dim] = obs
        if value is not None:
            x[:, obs_dim] = value
        staged_x[:] = x
        up = upload(stage, device)
        learning.observe(up[: k * row_dim].view(k, row_dim))
        x_t = up[k * row_dim :].view(k, expected_obs)
    return result
