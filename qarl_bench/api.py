"""The contracts between the host and its components.

Every component kind a plugin can register is described here: what the host hands it and what it must
hand back. Algorithms are batched over K seeds from the start (K = 1 is the plain case): each seed keeps
its own environment, replay buffer, RNG streams and results, and only the arithmetic is shared.

Array conventions: observations are float64 numpy arrays of shape (obs_dim,) for one environment and
(K, obs_dim) for a batch; actions are float arrays in [-1, 1] of shape (K, action_dim).
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Literal, Protocol

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PositiveFloat,
    PositiveInt,
    SerializerFunctionWrapHandler,
    Tag,
    ValidationInfo,
    field_validator,
    model_serializer,
)

OMIT_AT_DEFAULT = "omit_at_default"


def added_option(default: Any, description: str, **kwargs: Any) -> Any:
    """A field added after trials were stored: at its default it is left out of dumps.

    Trial ids hash the dumped parameters, environment and evaluation; a new option whose default
    keeps the old behaviour must not change the id of a trial that does not set it (old run folders
    resume), so only a value other than the default enters the dump.
    """
    return Field(default, description=description, json_schema_extra={OMIT_AT_DEFAULT: True},
                 **kwargs)


class Params(BaseModel):
    """Base of every component's parameter model: unknown keys are errors, values are immutable, and
    numbers are finite (``.inf`` and ``.nan`` are refused where they are written)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_serializer(mode="wrap")
    def _omit_added_defaults(self, handler: SerializerFunctionWrapHandler) -> Any:
        data = handler(self)
        if isinstance(data, dict):
            for name, info in type(self).model_fields.items():
                extra = info.json_schema_extra
                if isinstance(extra, dict) and extra.get(OMIT_AT_DEFAULT) and name in data \
                        and getattr(self, name) == info.default:
                    del data[name]
        return data


class NoParams(Params):
    """For components without parameters."""


# --------------------------------------------------------------------------------------------------
# Environments
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EnvSpec:
    """What an algorithm needs to know about a two-player environment."""

    obs_dim: int
    protagonist_action_dim: int
    adversary_action_dim: int  # 0 when the environment has no adversary
    horizon: int
    gamma: float
    adversary_axes: tuple[str, ...] = ()  # "body:axis" per adversary dimension, in action order
    adversary_bounds: tuple[float, ...] = ()  # the bound of each adversary dimension (N or N m)
    terminates_early: bool = False  # episodes may end before the horizon (e.g. quadruped upright <= 0)
    adversary_kind: str | None = None  # the declared adversary's kind (force, action, ...); None: none


class TwoPlayerEnv(abc.ABC):
    """One MuJoCo simulation shared by a protagonist (actuators) and an adversary of some kind.

    Zero-sum: ``step`` returns the protagonist's reward r; the adversary's is -r. The adversary action
    in [-1, 1] per dimension (``spec.adversary_action_dim``) is applied by the environment's adversary
    kind for exactly one control step: a force kind scales it to its bound and writes it to
    ``xfrc_applied``, an action kind mixes it into (or substitutes it for) the protagonist's action,
    an observation kind adds it, scaled, to the returned observation (docs/threat-models.md).
    ``reset(seed)`` fully determines the initial state of the episode.
    """

    spec: EnvSpec

    @abc.abstractmethod
    def reset(self, seed: int) -> np.ndarray:
        """Start an episode; clears every applied force; returns the flat observation."""

    @abc.abstractmethod
    def step(
        self, protagonist_action: np.ndarray, adversary_action: np.ndarray | None
    ) -> tuple[np.ndarray, float, bool, bool]:
        """Advance one control step: (observation, protagonist reward, terminated, truncated).

        ``adversary_action=None`` means no adversary this step. ``truncated`` is True at the horizon.
        """

    @abc.abstractmethod
    def perturb(self, values: Mapping[str, float]) -> None:
        """Set named robustness parameters (as declared for this environment) to the given values."""

    @abc.abstractmethod
    def restore(self) -> None:
        """Restore every perturbed model value to its nominal value, exactly."""

    def body_names(self) -> list[str]:
        """Bodies an adversary may push (for validation messages)."""
        return []

    def close(self) -> None:
        """Release the simulator."""


EnvFactory = Callable[[], TwoPlayerEnv]


Axis = Literal["x", "y", "z", "tx", "ty", "tz"]
"""Adversary axes: force along world x/y/z (N) or torque about world x/y/z (N m)."""


class AdversaryDecl(Params):
    """The force adversary (``kind: force``, the default): which bodies it pushes, along which axes,
    and how hard."""

    kind: Literal["force"] = added_option(
        "force", "the adversary kind: force (this), action, observation, or a plugin's (see "
        "docs/threat-models.md)"
    )
    bodies: dict[str, tuple[Axis, ...]] = Field(
        description="body name -> axes pushed at its centre of mass (x, y, z forces; tx, ty, tz torques)"
    )
    bound: PositiveFloat | dict[str, PositiveFloat] = Field(
        1.0, description="bound per axis, one number or one per body; action [-1, 1] is scaled to it"
    )

    def bound_of(self, body: str) -> float:
        return self.bound if isinstance(self.bound, float | int) else self.bound[body]


class ActionAdversaryDecl(Params):
    """``kind: action``: the adversary acts in the protagonist's action space (Tessler et al. 2019).

    noisy (NR-MDP): the executed action is ``(1 - alpha) * a_protagonist + alpha * a_adversary``;
    probabilistic (PR-MDP): with probability ``alpha``, drawn per step from the environment's own
    stream seeded by the episode seed, the adversary's action is executed instead.
    """

    kind: Literal["action"] = Field(description="the adversary kind")
    mode: Literal["noisy", "probabilistic"] = Field(
        "noisy", description="noisy: NR-MDP mixture; probabilistic: PR-MDP replacement"
    )
    alpha: float = Field(0.1, ge=0, le=1, description="the adversary's share (NR) or probability (PR)")

    @property
    def bound(self) -> float:
        return self.alpha


class ObservationAdversaryDecl(Params):
    """``kind: observation``: a bounded perturbation added to what the protagonist sees (SA-MDP,
    Zhang et al. 2020; trained as an RL player as ATLA, Zhang et al. 2021, does)."""

    kind: Literal["observation"] = Field(description="the adversary kind")
    bound: float = Field(0.05, ge=0, description="the largest perturbation of each perturbed "
                         "dimension (in its own units, or in standard deviations with scale: std)")
    dims: Literal["all"] | tuple[Annotated[int, Field(ge=0)], ...] = Field(
        "all", description="all, or the indices of the perturbed observation dimensions"
    )
    scale: Literal["absolute", "std"] = Field(
        "absolute", description="absolute: bound in the observation's units; std: bound times each "
        "dimension's standard deviation over nominal rollouts (measured once per task)"
    )

    @field_validator("dims")
    @classmethod
    def _distinct_dims(cls, dims):
        if dims != "all":
            if not dims:
                raise ValueError("dims lists at least one index (or all)")
            if len(set(dims)) != len(dims):
                raise ValueError(f"repeated index in dims {list(dims)}")
        return dims


class PluginAdversaryDecl(Params):
    """A plugin's adversary kind: its own parameters, validated by its params model at resolve time."""

    model_config = ConfigDict(extra="allow", frozen=True, allow_inf_nan=False)
    kind: str = Field(description="the registered adversary kind")


BUILTIN_ADVERSARY_KINDS = ("force", "action", "observation")


def _adversary_tag(value: Any) -> str:
    kind = value.get("kind", "force") if isinstance(value, dict) else getattr(value, "kind", "force")
    return kind if kind in BUILTIN_ADVERSARY_KINDS else "plugin"


AnyAdversaryDecl = Annotated[
    Annotated[AdversaryDecl, Tag("force")]
    | Annotated[ActionAdversaryDecl, Tag("action")]
    | Annotated[ObservationAdversaryDecl, Tag("observation")]
    | Annotated[PluginAdversaryDecl, Tag("plugin")],
    Discriminator(_adversary_tag),
]
"""An environment's adversary declaration, of any kind (``kind`` absent: force)."""


@dataclass(frozen=True)
class ThreatContext:
    """What an adversary kind is told about the environment it plays in, when that is built.

    ``model``/``data``: the MjModel and MjData; ``body_names[i]``: the name of body id i (0: the
    world); ``measure_observation_std()``: each observation dimension's standard deviation over
    nominal rollouts of this task (computed once per task and process, then cached).
    """

    model: Any
    data: Any
    body_names: tuple[str, ...]
    obs_dim: int
    protagonist_action_dim: int
    measure_observation_std: Callable[[], np.ndarray]


class Threat:
    """How an adversary's action changes one control step: one instance per environment.

    The adversary's action lies in [-1, 1]^``dim``; ``axes`` names each dimension and ``bounds`` gives
    its bound (what an action of 1 means, in the kind's units). Every step the environment calls
    ``before_step`` (it may write the simulator, e.g. forces, and returns the protagonist action the
    simulator executes), steps the simulator, then ``observation`` (what the protagonist is shown).
    ``adversary_action`` None means no adversary this step: the step must then be exactly the
    adversary-free step. ``reset(seed)`` is called at every episode start, before the simulator's.
    """

    axes: tuple[str, ...] = ()
    bounds: tuple[float, ...] = ()

    @property
    def dim(self) -> int:
        return len(self.axes)

    def reset(self, seed: int) -> None:
        """A new episode (seeded): reseed the kind's own random streams."""

    def before_step(self, protagonist_action: np.ndarray,
                    adversary_action: np.ndarray | None) -> np.ndarray:
        """The protagonist action (in [-1, 1]) the simulator executes this step."""
        return protagonist_action

    def observation(self, obs: np.ndarray, adversary_action: np.ndarray | None) -> np.ndarray:
        """The observation the step returns, from the simulator's ``obs``."""
        return obs


@dataclass(frozen=True)
class AdversaryKindComponent:
    """An adversary kind (a threat model): ``build(params, ctx)`` makes one environment's Threat.

    ``params`` is the kind's declaration model (it has a ``kind`` field); ``validate(params, ctx)``
    returns (path inside ``adversary:``, message) problems that depend on the task (e.g. an index
    out of range). ``scalable``: scaling the adversary's action by f in [0, 1] gives the same kind
    at f times its bound (force and observation; not the action kinds' mixture), which the
    force-budget curriculum needs.
    """

    name: str
    description: str
    params: type[Params]
    build: Callable[[Any, ThreatContext], Threat]
    validate: Callable[[Any, ThreatContext], list[tuple[tuple[str | int, ...], str]]] | None = None
    scalable: bool = True


MAX_POINTS = 1000
"""The most values one robustness parameter may declare (a grid has up to this squared)."""

_NOISES = ("observation_noise", "action_noise")
_NON_NEGATIVE = {
    "friction": "a friction (or friction scale)", "gear": "a gear (or gear scale)",
    "damping": "a damping (or damping scale)", "gravity": "a gravity (or gravity scale)",
    "observation_noise": "a noise sigma", "action_noise": "a noise sigma",
}


class PerturbationDecl(Params):
    """One robustness parameter of the evaluation: a physical model value set for a sweep or grid, or
    a Gaussian noise of the evaluation. Kinds: `mass` (a body's mass), `friction` (geoms' sliding
    friction), `gear` (the actuators' gear, `actuator_gear[:, 0]`: the force or torque per unit of
    control), `damping` (joint damping, `dof_damping`, of the dofs of `joints`), `gravity`
    (`opt.gravity`; absolute: its magnitude in m/s^2 along the nominal direction), `field` (any
    MjModel field), `option` (a setting of the environment), and two noises whose values are the
    standard deviation sigma: `observation_noise` (N(0, sigma^2) added to every dimension of what
    the policies observe, at reset and each step) and `action_noise` (N(0, sigma^2) added to the
    protagonist's action in its [-1, 1] units, clipped back to [-1, 1]). Each noise draws from its own
    generator, seeded by the episode's seed, so its numbers do not depend on batch mates. Every value
    is undone after its evaluation point: the model's arrays are copied back bit for bit, the noise
    is switched off."""

    kind: Literal["mass", "friction", "gear", "damping", "gravity", "field", "option",
                  "observation_noise", "action_noise"] = Field(
        description="mass: a body's mass; friction: sliding friction of geoms; gear: actuator gear; "
        "damping: joint damping; gravity: the gravity vector; field: any MjModel field;"
        " option: a setting of the environment itself, named by 'field' (e.g. 'wind');"
        " observation_noise, action_noise: Gaussian noise, the values are its sigma"
    )
    body: str | None = Field(None, description="mass: the body (field: the element name, if any)")
    bodies: tuple[str, ...] | None = Field(
        None, description="mass: several bodies set together (e.g. each arm of the acrobot)"
    )
    geoms: tuple[str, ...] | None = Field(None, description="friction: geoms to change (None: all geoms)")
    field: str | None = Field(None, description="field: the MjModel field name, e.g. 'geom_friction'")
    index: int | None = Field(None, description="field: the column of a 2-D field (e.g. 0 = sliding)")
    inertia: bool = Field(
        True, description="mass: scale the body's inertia with its mass (False: mass alone)"
    )
    mode: Literal["absolute", "scale"] = Field(
        "absolute", description="absolute: values are the quantity itself; scale: factors of the nominal"
        " (the noises are absolute: a sigma)"
    )
    range: tuple[float, float] = Field(description="inclusive [low, high] of the evaluated values")
    points: int = Field(11, ge=1, le=MAX_POINTS, description="number of values, both ends included")
    recompute_constants: bool = added_option(
        True, "mass, gear and field: recompute MuJoCo's derived constants (mj_setConst: subtree masses, "
        "inverse weights, actuator_acc0...) after the change, so the model is consistent; false: write "
        "the value alone, as the QARL authors' code does, so e.g. the subtreelinvel sensor that the "
        "cheetah, walker and hopper speed rewards read still divides by the nominal subtree mass"
    )
    actuators: tuple[str | int, ...] | None = added_option(
        None, "gear: the actuators to change, by name (or index, where the model names none, as "
        "gymnasium's do; None: every actuator)"
    )
    joints: tuple[str | int, ...] | None = added_option(
        None, "damping: the joints whose dofs change, by name (or index; None: every dof of the model)"
    )

    @field_validator("range")
    @classmethod
    def _increasing(cls, value: tuple[float, float], info: ValidationInfo) -> tuple[float, float]:
        low, high = value
        if low > high:
            raise ValueError(f"the range runs from low to high: write [{high:g}, {low:g}]")
        kind = info.data.get("kind")
        if kind == "mass" and low <= 0:
            raise ValueError(f"a mass (or mass scale) must be positive, the range starts at {low:g}")
        if kind in _NON_NEGATIVE and low < 0:
            raise ValueError(f"{_NON_NEGATIVE[kind]} cannot be negative, the range starts at {low:g}")
        return value

    @field_validator("mode")
    @classmethod
    def _noise_is_absolute(cls, value: str, info: ValidationInfo) -> str:
        kind = info.data.get("kind")
        if value == "scale" and kind in _NOISES:
            raise ValueError(f"{kind} has no nominal value to scale: its values are the sigma "
                             "itself (mode: absolute)")
        return value

    @field_validator("actuators", "joints", mode="before")
    @classmethod
    def _no_booleans(cls, value: Any) -> Any:
        if isinstance(value, list | tuple) and any(isinstance(v, bool) for v in value):
            raise ValueError("a name (or an index), not true/false")
        return value

    @field_validator("actuators", "joints")
    @classmethod
    def _own_kind(cls, value: tuple[str | int, ...] | None, info: ValidationInfo):
        kind, owner = info.data.get("kind"), {"actuators": "gear", "joints": "damping"}[info.field_name]
        if value is not None and kind is not None and kind != owner:
            raise ValueError(f"{info.field_name} is for kind: {owner}, not kind: {kind}")
        if value is not None and not value:
            raise ValueError(f"name at least one, or leave {info.field_name} out for all of them")
        return value

    @field_validator("points")
    @classmethod
    def _both_ends(cls, value: int, info: ValidationInfo) -> int:
        low, high = info.data.get("range") or (0.0, 0.0)
        if value == 1 and low != high:
            raise ValueError(f"1 evaluates only the low end {low:g}; both ends need points >= 2 "
                             f"(one value: range [{low:g}, {low:g}])")
        return value

    def values(self) -> np.ndarray:
        return np.linspace(self.range[0], self.range[1], self.points)


class EnvironmentDecl(Params):
    """A fully resolved environment: what one environment component builds."""

    id: str = Field(description="the name trials, tables and figures use, e.g. 'cheetah-run'")
    component: str = Field(description="the environment component that builds it")
    task: str = Field(description="dm_control 'domain/task', gymnasium id, or the component's own")
    adversary: AnyAdversaryDecl | None = None
    robustness: dict[str, PerturbationDecl] = Field(default_factory=dict)
    horizon: PositiveInt | None = Field(None, description="control steps per episode (default: budget)")
    gamma: float = Field(0.99, gt=0, le=1, description="discount of the protagonist's return")
    options: dict[str, Any] = Field(default_factory=dict, description="component-specific settings")


@dataclass(frozen=True)
class EnvironmentComponent:
    """A task preset or a generic backend (``dm_control``, ``gymnasium``).

    ``defaults`` is a partial EnvironmentDecl (as a dict) that a suite entry overrides key by key.
    ``validate(decl)`` returns problems as (location path inside the entry, message) pairs; it may load
    the model (e.g. to check body names). ``build(decl, horizon)`` makes one environment.
    ``max_reward_per_step(decl)`` is the largest reward one step can pay (dm_control: 1), or None when
    unknown; ``validate`` warns when a curriculum's threshold exceeds the return that bound allows.

    ``build=None`` makes the component a preset of the backend that ``defaults["component"]`` names
    (e.g. ``"dm_control"``): that backend builds it, and its ``validate`` and ``max_reward_per_step``
    serve where the preset gives none. A component with a ``build`` of its own is always built by it:
    its declarations name it as their ``component`` even where its defaults name another (only a
    ``build`` that is the named backend's own, as the built-in presets', keeps the backend's name).
    """

    name: str
    description: str
    defaults: Mapping[str, Any]
    build: Callable[[EnvironmentDecl, int], TwoPlayerEnv] | None = None
    validate: Callable[[EnvironmentDecl], list[tuple[tuple[str | int, ...], str]]] | None = None
    tags: tuple[str, ...] = ()
    max_reward_per_step: Callable[[EnvironmentDecl], float | None] | None = None


# --------------------------------------------------------------------------------------------------
# Curricula
# --------------------------------------------------------------------------------------------------


class Curriculum(abc.ABC):
    """A teacher over one scalar per episode (a temperature, or a latent mapped to a force budget).

    One instance per seed. The agent asks for the values of an iteration's episodes, reports
    (value, discounted return) pairs back, and logs ``log_state()`` into the learning curve.
    """

    @abc.abstractmethod
    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """The values for the next n episodes, shape (n,)."""

    @abc.abstractmethod
    def observe(self, values: np.ndarray, returns: np.ndarray) -> None:
        """Report finished episodes: their values and discounted protagonist returns."""

    def end_iteration(self, iteration: int) -> None:  # noqa: B027 - optional hook
        """Called once after every training iteration, after its ``observe``, with the 0-based index of
        the iteration just trained (schedules that move with time use it)."""

    @abc.abstractmethod
    def mean(self) -> float:
        """The current mean value (what the learning curve's adversary evaluation uses)."""

    @abc.abstractmethod
    def log_state(self) -> dict[str, float]:
        """Scalars describing the current state (shape, mean, accepted, target reached...).

        The built-in agents call it before the iteration's ``observe``, so iteration i's curve shows
        the state iteration i trained with."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]: ...

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class CurriculumContext:
    """What a curriculum factory is told about the trial."""

    iterations: int
    episodes_per_phase: int
    gamma: float
    horizon: int


# --------------------------------------------------------------------------------------------------
# Algorithms
# --------------------------------------------------------------------------------------------------


class Policy(Protocol):
    """A batched policy over K environments (one per seed); obs augmentation happens inside."""

    def act(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        """obs (K, obs_dim) -> actions (K, action_dim) in [-1, 1]."""
        ...


@dataclass(frozen=True)
class Budget:
    iterations: int
    episodes_per_phase: int
    horizon: int
    checkpoint_every: int = 1


@dataclass
class AgentContext:
    """Everything the host hands an algorithm when it builds a trial group.

    ``robustness`` is the environment's robustness parameters as the suite resolved them (name ->
    declaration with its kind, range and points): what ``TwoPlayerEnv.perturb`` accepts, and what an
    algorithm that randomizes the physics (domain randomization) samples from. ``environment`` is the
    whole resolved declaration (None in hand-made contexts).
    """

    spec: EnvSpec
    make_env: EnvFactory
    seeds: Sequence[int]
    budget: Budget
    device: str = "cpu"
    precision: str = "fp32"
    curriculum: Callable[[], Curriculum] | None = None  # builds one fresh curriculum per seed
    threads: int = 1
    robustness: Mapping[str, PerturbationDecl] = field(default_factory=dict)
    environment: EnvironmentDecl | None = None


class Agent(abc.ABC):
    """A trial group in training: K seeds of one (environment, algorithm, variant)."""

    @abc.abstractmethod
    def train_iteration(self, iteration: int) -> list[dict[str, float]]:
        """Run one training iteration for every seed; per seed, scalars for the learning curve."""

    @abc.abstractmethod
    def counters(self) -> list[dict[str, int]]:
        """Per seed: {"env_steps": ..., "updates": ...} so far."""

    @abc.abstractmethod
    def protagonist(self) -> Policy:
        """The protagonist as it is evaluated (QARL: temperature 0 appended)."""

    def adversary(self) -> Policy | None:
        """The trial's current adversary for evaluation, or None when it has none."""
        return None

    def curve_adversary(self) -> Policy | None:
        """The adversary the learning curve evaluates against (default: ``adversary()``)."""
        return self.adversary()

    def curve_protagonist(self) -> Policy:
        """The protagonist as the learning curve evaluates it (default: ``protagonist()``)."""
        return self.protagonist()

    def adversary_point(self) -> tuple[Policy, Policy | None] | None:
        """For an agent without a trained adversary (``adversary()`` None): the (protagonist,
        opponent) its final evaluation's ``adversary`` point plays, e.g. SAC against a zero-force
        adversary (None: no such point, the default)."""
        return None

    @abc.abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit for bit: nets, optimisers, buffers, curricula, RNGs."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class Capabilities:
    """What an algorithm needs, checked at validate time."""

    needs_adversary: bool = False  # trains against the environment's adversary (of its kind)
    adversary_kinds: tuple[str, ...] | None = None  # the kinds it trains against (None: any)
    scalable_adversary: bool = False  # trains only against kinds whose action scales their bound
    uses_curriculum: bool = False  # accepts a curriculum
    curriculum_required: bool = False
    default_curriculum: str | None = None  # used when the suite names none
    seed_batching: bool = False  # can train K seeds in one process
    phases_per_iteration: int = 1  # env steps per iteration = phases * episodes_per_phase * horizon
    updates_per_env_step: float = 1 / 3  # for the plan's estimate


Problems = list[tuple[tuple[str | int, ...], str]]
"""(location path, message) pairs; the path is inside the block being checked (e.g. ("ranges",
"pole_mass") inside an algorithm's ``params:``)."""


@dataclass(frozen=True)
class AlgorithmComponent:
    """An algorithm: ``build(params, ctx)`` makes the Agent of one trial group. ``build`` is the
    callable itself (e.g. the agent class), or a ``"module:Class"`` (or ``"module:function"``)
    reference to it, which the registry checks at registration and imports only when a trial builds
    (so that a plugin whose agent needs torch registers without importing it).

    ``update_rate(params)``: gradient steps per env step, for the plan's estimate (default:
    ``capabilities.updates_per_env_step``). ``validate(params, environment)``: problems of params that
    depend on the environment (e.g. a robustness parameter it does not declare), called by
    ``validate`` for every (environment, algorithm) pair of the suite, located under ``params:``.
    """

    name: str
    description: str
    params: type[Params]
    build: Callable[[Params, AgentContext], Agent] | str
    capabilities: Capabilities = field(default_factory=Capabilities)
    update_rate: Callable[[Params], float] | None = None  # gradient steps per env step, from params
    validate: Callable[[Params, EnvironmentDecl], Problems] | None = None


@dataclass(frozen=True)
class CurriculumComponent:
    name: str
    description: str
    params: type[Params]
    build: Callable[[Params, CurriculumContext], Curriculum]


@dataclass(frozen=True)
class MetricComponent:
    """A pure function that reduces the last axis of an array to a number.

    ``over="seeds"`` (the default): ``fn(scores)`` over per-seed scores, (n_seeds,) -> float, and
    (reps, n_seeds) -> (reps,) for the bootstrap's replicates; such a metric may be the report's
    statistic (``report: {metric: NAME}``) and is a column of the "every statistic" table.
    ``over="returns"``: ``fn(returns)`` over every nominal evaluation episode's return of the finished
    seeds of one (environment, algorithm), shape (n_seeds, episodes) -> float (e.g. the mean of the
    worst 10% of episodes); a column of the "per-episode statistics" table.
    """

    name: str
    description: str
    fn: Callable[[np.ndarray], float]
    over: Literal["seeds", "returns"] = "seeds"


@dataclass(frozen=True)
class ReporterComponent:
    """Writes one kind of report output: fn(report_context) -> list of written paths."""

    name: str
    description: str
    write: Callable[..., list[str]] | None = None
    default: bool = True
    live: Callable[[Any], Any] | None = None
    """``live(run_dir) -> sink`` for reporters that follow a run as it goes (``run --live NAME``):
    the driver calls ``sink.curve(trial, iteration, counters, metrics)`` for every learning-curve
    point it stores, and ``sink.close()`` at the end."""


# --------------------------------------------------------------------------------------------------
# Running: the options of a run, the events a trial group sends, the executor that runs the groups
# --------------------------------------------------------------------------------------------------

if TYPE_CHECKING:  # the host's types; an executor only passes them on
    from qarl_bench.run.cost import Calibration
    from qarl_bench.run.evaluation import EvalRow
    from qarl_bench.run.worker import GroupJob

MAX_RETRIES = 2


@dataclass(frozen=True)
class RunOptions:
    """How ``run_plan`` runs a plan: what ``qarl-bench run``'s options say (README, "Using it")."""

    jobs: int | None = None  # worker processes (None: the core count)
    executor: str = "local"  # the executor component's name
    rerun_failed: bool = False  # run the trials stored failed again
    seed_batch: int | None = None  # seeds trained together in one process (None: chosen per group)
    live: bool | None = None  # the live table (None: when the output is a terminal)
    live_reporters: tuple[str, ...] = ()  # reporters that follow the run (``run --live NAME``)
    timeout: float | None = None  # seconds per group attempt (None: the suite's ``budget.timeout``)
    max_retries: int = MAX_RETRIES  # a group whose worker died is retried this many times
    executor_options: Mapping[str, Any] = field(default_factory=dict)  # for the executor's ``make``
    calibration: Calibration | None = None  # this host's (``run.cost``): the ETA starts from its estimate


@dataclass(frozen=True)
class CurveEvent:
    """One seed's learning-curve point: its counters (env steps, updates, wall_s) and scalars."""

    trial_id: str
    iteration: int
    counters: dict[str, Any]
    metrics: dict[str, float]


@dataclass(frozen=True)
class DigestEvent:
    """One seed's iteration as 16 hex digits (what ``qarl-bench verify`` compares)."""

    trial_id: str
    iteration: int
    digest: str


@dataclass(frozen=True)
class TruncateEvent:
    """A resumed group continues after ``iteration``: the curve rows past it are dropped."""

    trial_id: str
    iteration: int


@dataclass(frozen=True)
class EvalEvent:
    """One evaluation point of one seed (a ``run.evaluation.EvalRow``)."""

    trial_id: str
    row: EvalRow


@dataclass(frozen=True)
class ProgressEvent:
    """Where a group is: ``phase`` "starting", "train" (with ``iteration`` of ``iterations``),
    "evaluate" (with ``point`` of ``points``), or an executor's own (e.g. "retry 1 on HOST")."""

    group_id: str
    phase: str
    iteration: int | None = None  # iterations trained so far
    iterations: int | None = None
    env_steps_per_s: float | None = None
    point: int | None = None  # evaluation points played so far
    points: int | None = None


@dataclass(frozen=True)
class LogEvent:
    """A line for the user about a group (e.g. a worker that died and is retried)."""

    group_id: str
    line: str


Event = CurveEvent | DigestEvent | TruncateEvent | EvalEvent | ProgressEvent | LogEvent
"""What a trial group sends the driver while it runs. Frozen dataclasses of plain values: they pickle,
so they travel through pipes, queues and Ray. The first four write the store (``STORED_EVENTS``)."""

STORED_EVENTS = (CurveEvent, DigestEvent, TruncateEvent, EvalEvent)

OnEvent = Callable[[Event], None]


@dataclass
class GroupResult:
    """How one attempt at a trial group ended; ``counters`` has one dict per trial of the group."""

    ok: bool
    error: str | None
    counters: list[dict[str, Any]]
    events: int = 0  # events this attempt emitted before its result (an executor delivers them all)
    fatal: bool = False  # the run folder cannot be written: the driver stops the run (error says why)
    # per trial, the rows it must have in the store: {"iterations": n, "evaluations": [[kind, point]]}
    rows: list[dict[str, Any]] = field(default_factory=list)
    # every event of the attempt, carried by the result when its transport broke (the ray executor's
    # events queue died): the driver stores them from here instead
    replay: list[Event] = field(default_factory=list)

    @classmethod
    def failure(cls, job: GroupJob, reason: str) -> GroupResult:
        """The group failed with ``reason`` (one line for the user, or a traceback) before it ended."""
        return cls(False, reason, [{} for _ in job.trials])


Work = Callable[["GroupJob", OnEvent], GroupResult]
"""``work(job, on_event) -> GroupResult``: trains (or resumes) and evaluates one group, handing every
event to ``on_event`` before it returns; it never raises (a failure is a failed result). It pickles
(a module-level function), so an executor may send it to another process with the job."""


class Executor(Protocol):
    """Runs trial groups and hands their events and results back to the driver.

    ``run(jobs, work, on_event)`` runs each job (a group: ``job.id``, ``job.trials``, ``job.run_dir``,
    ``job.timeout`` seconds per attempt or None, ``job.max_retries``; it pickles) by calling
    ``work(job, emit)`` wherever it likes, and yields ``(job, result)`` as each group ends, in any
    order. Every event of an attempt reaches ``on_event``, in the order it was emitted and in the
    driver's thread (the one iterating ``run``), before that attempt's result is yielded
    (``result.events`` says how many there were); an executor that cannot deliver them returns them in
    ``result.replay``. An executor that stops a group (a timeout, a dead worker past its retries)
    yields ``GroupResult.failure(job, reason)``. ``stop()`` ends every group still running (Ctrl-C);
    the driver calls it, then stops iterating. The store and the run folder's files are the driver's:
    an executor writes neither.
    """

    def run(self, jobs: Sequence[GroupJob], work: Work, on_event: OnEvent
            ) -> Iterator[tuple[GroupJob, GroupResult]]: ...

    def stop(self) -> None: ...


@dataclass(frozen=True)
class ExecutorComponent:
    """An executor: ``make(jobs, **options) -> Executor``; ``jobs`` is ``--jobs`` (or the core count),
    ``options`` what the command line gives that executor (the ray executor's ``address``, ``cpus``,
    ``gpus``, ``memory``)."""

    name: str
    description: str
    make: Callable[..., Executor]
