"""The built-in adversary kinds (threat models): force, action (NR-MDP / PR-MDP) and observation.

Each kind owns the adversary's action space and how its action changes one control step (see
``qarl_bench.api.Threat``); the environments call only the kind, never force code directly, so the
rollout, evaluation, best response, PettingZoo adapter and rendering work for every kind alike.
Formulas, sources and parameters: docs/threat-models.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:  # the ufunc itself: np.clip's Python wrapper alone costs a tenth of a control step
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - older numpy
    _clip = np.clip

from qarl_bench.api import (
    ActionAdversaryDecl,
    AdversaryDecl,
    AdversaryKindComponent,
    ObservationAdversaryDecl,
    PluginAdversaryDecl,
    Threat,
    ThreatContext,
)
from qarl_bench.envs.forces import AdversaryForces, adversary_problems
from qarl_bench.errors import UserError

PR_MDP_STREAM = 0x5052  # the PR-MDP coin's stream, beside the episode seed ("PR")

Problems = list[tuple[tuple[str | int, ...], str]]


class ForceThreat(Threat):
    """Forces and torques on declared bodies, written to ``xfrc_applied`` (RARL, QARL)."""

    def __init__(self, decl: AdversaryDecl, ctx: ThreatContext):
        self.forces = AdversaryForces(decl, list(ctx.body_names))
        self.axes = self.forces.axes
        self.bounds = tuple(float(b) for b in self.forces.scale)
        self._xfrc = ctx.data.xfrc_applied.reshape(-1)

    def rebind(self, data: Any) -> None:
        """The simulator's MjData after a reset that may have replaced its arrays."""
        self._xfrc = data.xfrc_applied.reshape(-1)

    def before_step(self, protagonist_action, adversary_action):
        self.forces.write(self._xfrc, adversary_action)
        return protagonist_action


class ActionThreat(Threat):
    """NR-MDP: ``(1 - alpha) a_p + alpha a_adv``; PR-MDP: ``a_adv`` with probability alpha."""

    def __init__(self, decl: ActionAdversaryDecl, ctx: ThreatContext):
        self.mode, self.alpha = decl.mode, float(decl.alpha)
        n = ctx.protagonist_action_dim
        self.axes = tuple(f"action:{i}" for i in range(n))
        self.bounds = (self.alpha,) * n
        self._rng = np.random.default_rng(0)
        self.replaced = False  # PR-MDP: whether the last step executed the adversary's action

    def reset(self, seed: int) -> None:
        self._rng = np.random.default_rng([int(seed), PR_MDP_STREAM])

    def before_step(self, protagonist_action, adversary_action):
        if self.mode == "probabilistic":
            # The coin is drawn every step, adversary or not, so its stream does not depend on it.
            self.replaced = bool(self._rng.random() < self.alpha)
            if adversary_action is None or not self.replaced:
                return protagonist_action
            return _clip(np.asarray(adversary_action, dtype=np.float64), -1.0, 1.0)
        if adversary_action is None or self.alpha == 0.0:
            return protagonist_action
        adv = _clip(np.asarray(adversary_action, dtype=np.float64), -1.0, 1.0)
        return (1.0 - self.alpha) * protagonist_action + self.alpha * adv


class ObservationThreat(Threat):
    """``obs[dims] + bound * scale * clip(a_adv, -1, 1)``: the protagonist's view, perturbed."""

    def __init__(self, decl: ObservationAdversaryDecl, ctx: ThreatContext):
        dims = range(ctx.obs_dim) if decl.dims == "all" else decl.dims
        self.dims = np.asarray(list(dims), dtype=np.intp)
        if self.dims.size and self.dims.max() >= ctx.obs_dim:
            raise UserError(f"observation adversary: dims {list(decl.dims)} out of range for "
                            f"{ctx.obs_dim} observation dimensions")
        per_dim = np.full(self.dims.size, float(decl.bound))
        self.std: np.ndarray | None = None
        if decl.scale == "std":
            self.std = np.asarray(ctx.measure_observation_std(), dtype=np.float64)
            per_dim = per_dim * self.std[self.dims]
        self.scale = per_dim
        self.axes = tuple(f"obs:{int(d)}" for d in self.dims)
        self.bounds = tuple(float(b) for b in per_dim)
        self.last_true: np.ndarray | None = None  # the simulator's observation of the last step

    def observation(self, obs, adversary_action):
        self.last_true = obs
        if adversary_action is None or not self.scale.any():
            return obs
        seen = np.array(obs, dtype=np.float64)
        seen[self.dims] += self.scale * _clip(np.asarray(adversary_action, dtype=np.float64),
                                              -1.0, 1.0)
        return seen


def _force_problems(decl: AdversaryDecl, ctx: ThreatContext) -> Problems:
    return [((p[1:] if p[:1] == ("adversary",) else p), m)
            for p, m in adversary_problems(decl, list(ctx.body_names[1:]))]


def _observation_problems(decl: ObservationAdversaryDecl, ctx: ThreatContext) -> Problems:
    if decl.dims == "all":
        return []
    return [(("dims", i), f"index {d} out of range: the task has {ctx.obs_dim} observation "
             f"dimensions (0..{ctx.obs_dim - 1})")
            for i, d in enumerate(decl.dims) if d >= ctx.obs_dim]


def adversary_kinds() -> list[AdversaryKindComponent]:
    return [
        AdversaryKindComponent(
            name="force", params=AdversaryDecl, build=ForceThreat, validate=_force_problems,
            description="forces and torques on named bodies (RARL, Pinto et al. 2017; QARL)",
        ),
        AdversaryKindComponent(
            name="action", params=ActionAdversaryDecl, build=ActionThreat, scalable=False,
            description="the protagonist's action mixed with (NR-MDP) or replaced by (PR-MDP) the "
                        "adversary's (Tessler et al. 2019)",
        ),
        AdversaryKindComponent(
            name="observation", params=ObservationAdversaryDecl, build=ObservationThreat,
            validate=_observation_problems,
            description="a bounded perturbation of what the protagonist sees (SA-MDP, Zhang et al. "
                        "2020; ATLA, Zhang et al. 2021)",
        ),
    ]


_BUILTIN = {c.name: c for c in adversary_kinds()}
_PLUGINS: dict[str, AdversaryKindComponent] = {}


def remember_kind(component: AdversaryKindComponent) -> None:
    """Called by the registry for every kind it registers, so that environments (built from their
    declaration alone) find a plugin's kind in the process that loaded it."""
    if component.name not in _BUILTIN:
        _PLUGINS[component.name] = component


def kind_component(kind: str) -> AdversaryKindComponent:
    """The component of an adversary kind: a built-in's, else a plugin's the registry loaded."""
    component = _BUILTIN.get(kind) or _PLUGINS.get(kind)
    if component is None:
        raise UserError(f"unknown adversary kind {kind!r} (a plugin's kind is known once the "
                        "registry has loaded its plugin); known: " + ", ".join([*_BUILTIN, *_PLUGINS]))
    return component


def make_threat(decl: Any, ctx: ThreatContext) -> Threat:
    """The Threat of one environment from its adversary declaration (any kind)."""
    component = kind_component(decl.kind)
    if isinstance(decl, PluginAdversaryDecl):
        decl = component.params.model_validate(decl.model_dump(mode="json"))
    return component.build(decl, ctx)
