"""The machinery every SAC-family agent shares: K environments, a protagonist and (optionally) an
adversary, per-seed random streams, evaluation policies, counters and a complete checkpoint.

``TwoPhaseAgent`` is the RARL loop: each iteration an adversary phase (only the adversary learns)
then a protagonist phase (only the protagonist learns). Subclasses decide the per-episode values of
an iteration (``plan``) and what happens with the finished episodes (``finish``), which is all that
separates RARL, QARL and the curriculum baselines.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from qarl_bench.api import Agent, AgentContext
from qarl_bench.sac.engine import ActionTransform, PhaseResult, run_phase
from qarl_bench.sac.learner import SAC
from qarl_bench.sac.nets import LOG_STD_MAX, LOG_STD_MIN, TanhGaussianActor
from qarl_bench.sac.params import SACParams
from qarl_bench.sac.seeding import (
    load_numpy_states,
    load_torch_states,
    numpy_states,
    numpy_streams,
    per_seed_randn,
    torch_states,
    torch_streams,
)


class SACPolicy:
    """A player as the host's batched Policy; the observation augmentation happens inside.

    ``extra()`` returns the (K,) values appended to the observations (None: nothing appended).
    Stochastic actions draw from the policy's own per-seed evaluation streams, so evaluating never
    disturbs training.
    """

    def __init__(
        self,
        player: SAC,
        generators: Sequence[torch.Generator],
        extra: Callable[[], np.ndarray | None] = lambda: None,
    ):
        self.player, self.generators, self.extra = player, generators, extra
        self._noise: dict[tuple[int, int], tuple] = {}  # act_batch's per-slot episode streams

    def act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        values = self.extra()
        if values is not None:
            obs = np.concatenate([obs, np.asarray(values, dtype=np.float64)[:, None]], axis=1)
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.player.device)
        noise = None
        if not deterministic:
            noise = per_seed_randn(self.generators, (self.player.act_dim,), self.player.device)
        return self.player.act(x, noise).cpu().numpy().astype(np.float64)

    @property
    def batchable(self) -> bool:
        """Whether ``act_batch`` can play this player: a SAC player with its squashed Gaussian actor
        (MixedNE-LD's deterministic actors keep the unbatched evaluation)."""
        return isinstance(self.player, SAC) and isinstance(self.player.actor, TanhGaussianActor)

    def act_batch(self, obs: np.ndarray, deterministic: bool, episodes: np.ndarray,
                  steps: np.ndarray) -> np.ndarray:
        """obs (K, W, O) -> actions (K, W, A) through one (K, W, .) product per layer (the batched
        evaluation). Stochastic noise comes from each row's own stream, keyed by this policy's
        per-seed evaluation stream and the row's episode seed, indexed by its step: a row's actions
        depend on nothing else, and the policy's sequential streams are left untouched."""
        values = self.extra()
        if values is not None:
            column = np.broadcast_to(np.asarray(values, dtype=np.float64)[:, None, None],
                                     (*obs.shape[:2], 1))
            obs = np.concatenate([obs, column], axis=2)
        player = self.player
        x = torch.as_tensor(obs, dtype=torch.float32, device=player.device)
        with torch.no_grad(), player.autocast():
            mean, log_std = player.actor.net(x).float().split(player.act_dim, dim=-1)
        if deterministic:
            return torch.tanh(mean).cpu().numpy().astype(np.float64)
        noise = torch.as_tensor(self._episode_noise(episodes, steps), device=player.device)
        std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX).exp_()
        return std.mul_(noise).add_(mean).tanh_().cpu().numpy().astype(np.float64)

    _NOISE_CHUNK = 1024  # steps of one episode's noise drawn at a time

    def _episode_noise(self, episodes: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """(K, W, A) standard normal noise: row (k, w) is step ``steps[k, w]`` of the stream seeded
        by (seed k's evaluation stream, episode ``episodes[k, w]``); padded rows (-1) get zeros."""
        cache = self._noise
        out = np.zeros((*episodes.shape, self.player.act_dim), dtype=np.float32)
        for k, w in zip(*np.nonzero(episodes >= 0), strict=True):
            key = (int(self.generators[k].initial_seed()), int(episodes[k, w]))
            entry = cache.get((k, w))
            if entry is None or entry[0] != key:
                entry = (key, np.random.default_rng(list(key)), [])
                cache[k, w] = entry
            _, rng, blocks = entry
            t = int(steps[k, w])
            while t >= len(blocks) * self._NOISE_CHUNK:
                blocks.append(rng.standard_normal((self._NOISE_CHUNK, self.player.act_dim),
                                                  dtype=np.float32))
            out[k, w] = blocks[t // self._NOISE_CHUNK][t % self._NOISE_CHUNK]
        return out


def _prefixed(logs: dict[str, float], role: str) -> dict[str, float]:
    out = {}
    for key, value in logs.items():
        if key == "temperature":
            out[f"alpha/{role}"] = value
        else:
            out[key if role == "protagonist" else f"adversary/{key}"] = value
    return out


class SACFamilyAgent(Agent):
    """K seeds of one SAC-family algorithm; subclasses write ``train_iteration``.

    The adversary player (``with_adversary``) acts in the environment's adversary kind's space:
    ``adversary_act_dim`` None means ``spec.adversary_action_dim`` (forces on the declared axes, an
    action of the protagonist's dimension for ``kind: action``, a perturbation per observed dimension
    for ``kind: observation``; docs/threat-models.md). A number sizes an adversary whose output the
    agent's own ``ActionTransform`` maps onto that space before the environment sees it.
    """

    def __init__(
        self,
        params: SACParams,
        ctx: AgentContext,
        *,
        with_adversary: bool,
        obs_extra: int = 0,
        protagonist_learns_temperature: bool = True,
        adversary_learns_temperature: bool = True,
        protagonist_act_dim: int | None = None,
        adversary_act_dim: int | None = None,
    ):
        self.params, self.ctx, self.spec = params, ctx, ctx.spec
        self.seeds = [int(s) for s in ctx.seeds]
        self.k = len(self.seeds)
        self.device = torch.device(params.device or ctx.device)
        precision = params.precision or ctx.precision
        self.envs = [ctx.make_env() for _ in self.seeds]
        budget = ctx.budget
        # Each player stores at most one phase per iteration; a buffer larger than that is unused.
        capacity = min(params.buffer_size, budget.iterations * budget.episodes_per_phase
                       * self.spec.horizon)
        obs_dim = self.spec.obs_dim + obs_extra

        def player(role: str, act_dim: int, learns: bool) -> SAC:
            own = params
            if role == "adversary" and getattr(params, "adversary_hidden", None) is not None:
                own = params.model_copy(update={"hidden": params.adversary_hidden})
            return SAC(own, obs_dim=obs_dim, act_dim=act_dim, seeds=self.seeds, role=role,
                       gamma=self.spec.gamma, capacity=max(capacity, 1), device=self.device,
                       precision=precision, learn_temperature=learns)

        self.protagonist_player = player(
            "protagonist", protagonist_act_dim or self.spec.protagonist_action_dim,
            protagonist_learns_temperature,
        )
        self.adversary_player = None
        if with_adversary:
            if self.spec.adversary_action_dim == 0 and adversary_act_dim is None:
                raise ValueError("this algorithm needs an environment with an adversary")
            self.adversary_player = player(
                "adversary", adversary_act_dim or self.spec.adversary_action_dim,
                adversary_learns_temperature,
            )
        self.episode_rngs = numpy_streams(self.seeds, "episodes")
        self.evaluation_rngs = {
            role: torch_streams(self.seeds, role, "evaluate", device=self.device)
            for role in ("protagonist", "adversary")
        }
        self.env_steps = 0
        self.iterations_done = 0

    # --- training ----------------------------------------------------------------------------------
    def phase(
        self,
        learner: str,
        *,
        adversary: bool = True,
        values: np.ndarray | None = None,
        temperatures: np.ndarray | None = None,
        adversary_scale: float | np.ndarray = 1.0,
        transform: ActionTransform | None = None,
        store_executed: bool = False,
    ) -> PhaseResult:
        """One training phase of ``episodes_per_phase`` episodes in which ``learner`` learns."""
        result = run_phase(
            self.envs,
            protagonist=self.protagonist_player,
            adversary=self.adversary_player if adversary else None,
            learner=learner,
            episodes=self.ctx.budget.episodes_per_phase,
            episode_rngs=self.episode_rngs,
            values=values,
            temperatures=temperatures,
            adversary_scale=adversary_scale,
            transform=transform,
            store_executed=store_executed,
        )
        self.env_steps += result.env_steps
        return result

    def player_logs(self) -> list[dict[str, float]]:
        """Per seed, the players' averaged losses and temperatures since the last call."""
        out = [_prefixed(d, "protagonist") for d in self.protagonist_player.pop_logs()]
        if self.adversary_player is not None:
            for row, d in zip(out, self.adversary_player.pop_logs(), strict=True):
                row.update(_prefixed(d, "adversary"))
        return out

    def counters(self) -> list[dict[str, int]]:
        updates = self.protagonist_player.updates
        if self.adversary_player is not None:
            updates += self.adversary_player.updates
        return [{"env_steps": self.env_steps, "updates": updates} for _ in self.seeds]

    # --- evaluation --------------------------------------------------------------------------------
    def protagonist_extra(self) -> np.ndarray | None:
        """Values appended to the protagonist's observation at evaluation (None: nothing)."""
        return None

    def adversary_extra(self) -> np.ndarray | None:
        return self.protagonist_extra()

    def protagonist(self) -> SACPolicy:
        return SACPolicy(self.protagonist_player, self.evaluation_rngs["protagonist"],
                         self.protagonist_extra)

    def adversary(self) -> SACPolicy | None:
        if self.adversary_player is None:
            return None
        return SACPolicy(self.adversary_player, self.evaluation_rngs["adversary"],
                         self.adversary_extra)

    # --- checkpoint --------------------------------------------------------------------------------
    def extra_state(self) -> dict[str, Any]:
        """A subclass's own state (curricula and their streams) for the checkpoint."""
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "protagonist": self.protagonist_player.state_dict(),
            "adversary": None if self.adversary_player is None else self.adversary_player.state_dict(),
            "episode_rngs": numpy_states(self.episode_rngs),
            "evaluation_rngs": {r: torch_states(g) for r, g in self.evaluation_rngs.items()},
            "env_steps": self.env_steps,
            "iterations_done": self.iterations_done,
            "extra": self.extra_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if list(state["seeds"]) != self.seeds:
            raise ValueError(f"checkpoint of seeds {state['seeds']} loaded into seeds {self.seeds}")
        self.protagonist_player.load_state_dict(state["protagonist"])
        if self.adversary_player is not None:
            self.adversary_player.load_state_dict(state["adversary"])
        load_numpy_states(self.episode_rngs, state["episode_rngs"])
        for role, gens in self.evaluation_rngs.items():
            load_torch_states(gens, state["evaluation_rngs"][role])
        self.env_steps = state["env_steps"]
        self.iterations_done = state["iterations_done"]
        self.load_extra_state(state["extra"])


@dataclass
class EpisodePlan:
    """What the episodes of one two-phase iteration use, each (K, episodes_per_phase) or None."""

    values: np.ndarray | None = None  # appended to both players' observations
    adversary_temperatures: np.ndarray | None = None  # the adversary's per-transition temperature
    protagonist_temperatures: np.ndarray | None = None
    adversary_scale: float | np.ndarray = 1.0  # multiplies the adversary's action in training


class TwoPhaseAgent(SACFamilyAgent):
    """The RARL loop: an adversary phase, then a protagonist phase, each against the other frozen."""

    def plan(self, iteration: int) -> EpisodePlan:
        return EpisodePlan()

    def finish(
        self, iteration: int, adversary_phase: PhaseResult, protagonist_phase: PhaseResult
    ) -> list[dict[str, float]]:
        """After both phases: feed curricula, return extra per-seed scalars for the curve."""
        return [{} for _ in self.seeds]

    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        plan = self.plan(iteration)
        common = {"values": plan.values, "adversary_scale": plan.adversary_scale}
        adversary_phase = self.phase("adversary", temperatures=plan.adversary_temperatures,
                                     **common)
        protagonist_phase = self.phase("protagonist", temperatures=plan.protagonist_temperatures,
                                       **common)
        extra = self.finish(iteration, adversary_phase, protagonist_phase)
        self.iterations_done += 1
        out = []
        for s, (logs, more) in enumerate(zip(self.player_logs(), extra, strict=True)):
            row = {
                "train/return": protagonist_phase.mean_return(s),
                "train/adversary_phase_return": adversary_phase.mean_return(s),
            }
            row.update(logs)
            row.update(more)
            out.append(row)
        return out
