"""The suite file's schema (pydantic v2, unknown keys are errors) and profile overrides.

The component-specific blocks (an algorithm's ``params``, a curriculum's parameters, an environment's
adversary and robustness) are validated by the models their owners declare, at resolve time, with their
locations kept; so are ``evaluation`` and ``report``, by ``EvaluationConfig`` and ``ReportConfig`` below
(the host's own blocks: their models live here so that validating a suite needs neither the runner nor
the report writer).
"""

from __future__ import annotations

import copy
import re
import unicodedata
from typing import Annotated, Any, Literal

from pydantic import Field, NonNegativeInt, PositiveInt, field_validator, model_validator

from qarl_bench.api import Params, added_option
from qarl_bench.suite.loader import Located

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")

# Declared maxima: far above any real study, low enough that validate and plan stay instant and that
# every name still fits a file name (the run folder is runs/<name>-<profile>).
MAX_NAME = 64
MAX_LABEL = 64
MAX_SEEDS = 1000
MAX_SEED = 2**31 - 1
MAX_ITERATIONS = 1_000_000
MAX_EPISODES = 10_000
MAX_HORIZON = 1_000_000
MAX_SEED_BATCH = 1024
MAX_TRIALS = 20_000


def name_problem(text: str) -> str | None:
    """Why ``text`` cannot name a suite or profile (it names a folder), or None."""
    if len(text) > MAX_NAME:
        return f"at most {MAX_NAME} characters (it names a folder), got {len(text)}"
    if not NAME.match(text):
        return "use letters, digits, '_', '-' and '.' (it names a folder)"
    return None


# Format characters (U+202E right-to-left override, U+200B zero width space, ...), line and
# paragraph separators, private-use, surrogate and unassigned code points.
HIDDEN_CATEGORIES = frozenset({"Cf", "Zl", "Zp", "Co", "Cs", "Cn"})


def label_problem(text: str) -> str | None:
    """Why ``text`` cannot be a label or id (tables, figures and live folders use it), or None."""
    if not text or text != text.strip():
        return "a label must not be empty or start or end with a space"
    if len(text) > MAX_LABEL:
        return f"at most {MAX_LABEL} characters, got {len(text)}"
    if any(c in text for c in "/\\\t\n\r") or text in (".", ".."):
        return "a label must not hold '/', '\\' or a line break, nor be '.' or '..'"
    hidden = next((c for c in text if unicodedata.category(c) in HIDDEN_CATEGORIES), None)
    if hidden is not None:  # it would reorder or hide what tables, figures and terminals show
        name = unicodedata.name(hidden, "unnamed")
        return (f"a label must not hold invisible or direction-changing characters "
                f"(U+{ord(hidden):04X} {name})")
    return None


def _label(value: str | None) -> str | None:
    if value is not None:
        problem = label_problem(value)
        if problem:
            raise ValueError(problem)
    return value


class BudgetConfig(Params):
    iterations: PositiveInt = Field(200, le=MAX_ITERATIONS, description="training iterations per trial")
    episodes_per_phase: PositiveInt = Field(
        5, le=MAX_EPISODES,
        description="episodes per phase (QARL/RARL: 2 phases per iteration, one per player)",
    )
    horizon: PositiveInt = Field(500, le=MAX_HORIZON, description="control steps per episode")
    checkpoint_every: PositiveInt = Field(
        5, le=MAX_ITERATIONS,
        description="iterations between checkpoints (an interrupted trial resumes from the last)",
    )
    timeout: float | None = Field(
        None, gt=0, allow_inf_nan=False,
        description="seconds a trial group may run (per attempt); past it the group is stopped and "
                    "stored failed with the reason, the rest goes on (default: no limit; not part of "
                    "the trial id)",
    )


class CurriculumEntry(Params):
    """``{name: self-paced-gamma, epsilon: 0.5}``: parameters inline or under ``params:``."""

    name: str = Field(description="a registered curriculum")
    label: str | None = Field(None, description="the name tables use (default: the name)")
    params: dict[str, Any] = Field(default_factory=dict)

    _check_label = field_validator("label")(_label)

    @model_validator(mode="before")
    @classmethod
    def _inline_params(cls, data: Any) -> Any:
        if isinstance(data, dict):
            inline = {k: v for k, v in data.items() if k not in ("name", "label", "params")}
            if inline:
                data = {k: v for k, v in data.items() if k in ("name", "label", "params")}
                data["params"] = {**inline, **data.get("params", {})}
        return data


CurriculumRef = str | CurriculumEntry


class AlgorithmEntry(Params):
    name: str = Field(description="a registered algorithm")
    label: str | None = Field(None, description="the name tables use (default: name[curriculum])")
    params: dict[str, Any] = Field(default_factory=dict, description="validated by the algorithm")
    curriculum: CurriculumRef | list[CurriculumRef] | None = Field(
        None, description="one curriculum, or a list (one variant each), by name or label"
    )
    environments: list[str] | None = Field(
        None, description="only these environment ids (e.g. a task-specific threshold); default all"
    )

    _check_label = field_validator("label")(_label)


class EnvironmentCurriculum(Params):
    """Per-task settings of the curricula trained on this environment: stated once here, used by every
    curriculum of every algorithm on the task (QARL, Force-Curriculum, the ablations) that has the
    setting, unless the curriculum's own entry in the suite sets it."""

    xi: float | None = Field(
        None, description="performance threshold on the discounted return of every self-paced "
        "curriculum on this task (the paper: 10 by default, 1 on hopper); default: the curriculum's own"
    )


class EnvironmentEntry(Params):
    """Exactly one of preset / dm_control / gymnasium / component names the environment."""

    preset: str | None = Field(None, description="a registered preset, e.g. cheetah-run")
    dm_control: str | None = Field(None, description="a dm_control suite task, 'domain/task'")
    gymnasium: str | None = Field(None, description="a gymnasium MuJoCo id, e.g. HalfCheetah-v5")
    component: str | None = Field(None, description="another registered environment component")
    task: str | None = Field(None, description="the component's task (with component:)")
    id: str | None = Field(None, description="the name tables use (default: from the preset/task)")
    adversary: dict[str, Any] | None | Literal[False] = Field(
        None, description="the adversary: {bodies: {body: [axes]}, bound: N} (kind: force, the default), "
        "{kind: action, mode: noisy|probabilistic, alpha: A}, {kind: observation, bound: B, dims: "
        "all|[i...], scale: absolute|std} or a plugin kind's; false removes a preset's adversary"
    )
    robustness: dict[str, Any] | None = Field(None, description="name -> perturbation declaration")
    horizon: PositiveInt | None = Field(
        None, le=MAX_HORIZON, description="control steps per episode (default: budget)"
    )
    gamma: float | None = Field(None, gt=0, le=1, description="discount (default 0.99)")
    options: dict[str, Any] | None = Field(None, description="component-specific settings")
    curriculum: EnvironmentCurriculum | None = Field(
        None, description="per-task curriculum settings, e.g. {xi: 1}: every curriculum of the task uses "
        "them unless its own entry sets them"
    )

    _check_id = field_validator("id")(_label)

    @model_validator(mode="after")
    def _one_source(self) -> EnvironmentEntry:
        given = [k for k in ("preset", "dm_control", "gymnasium", "component") if getattr(self, k)]
        if len(given) != 1:
            raise ValueError(
                "an environment needs exactly one of preset, dm_control, gymnasium, component"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self


class MatrixFilter(Params):
    environment: str | list[str] | None = None
    algorithm: str | list[str] | None = None
    seed: int | list[int] | None = None


# --------------------------------------------------------------------------------------------------
# The host's blocks: evaluation (played by run.evaluation) and report (read by report.write)
# --------------------------------------------------------------------------------------------------


class BestResponseConfig(Params):
    """A fresh adversary trained against the frozen protagonist: the worst case the protagonist meets."""

    steps: PositiveInt = Field(
        50_000, le=10**9, description="environment steps of the fresh adversary's training"
    )
    episodes_per_phase: PositiveInt = Field(
        5, le=10_000, description="episodes per training iteration of the fresh adversary"
    )
    seed: int = Field(
        2_000_000, ge=0, le=2**31 - 1,
        description="base of the fresh adversary's training seeds (offset by trial seed)",
    )


class EvaluationConfig(Params):
    """What the final evaluation of every trial measures (the suite's ``evaluation:`` block)."""

    episodes: PositiveInt = Field(20, le=10_000, description="episodes per evaluation point and seed")
    deterministic: bool = Field(
        True,
        description="evaluate the policies' mean actions; the released paper code evaluated "
        "stochastic policies (set false to match it)",
    )
    seed: int = Field(
        1_000_000, ge=0, le=2**31 - 1,
        description="base of the evaluation episode seeds: separate from training seeds and the "
        "same for every algorithm, so that comparisons are paired",
    )
    nominal: bool = Field(True, description="evaluate with no adversary and nominal physics")
    adversary: bool = Field(True, description="evaluate against the trial's own final adversary")
    sweeps: bool = Field(True, description="sweep each robustness parameter alone, no adversary")
    grid: bool | tuple[str, str] = Field(
        True,
        description="2-D grid over two robustness parameters, no adversary (the paper's heatmaps); "
        "true: the first two declared parameters; a pair names them",
    )
    best_response: BestResponseConfig | None = Field(
        None, description="train a fresh adversary against the final protagonist and evaluate vs it"
    )
    curve_episodes: PositiveInt = Field(
        2, le=1000, description="learning-curve episodes per iteration, each vs the adversary and nominal"
    )
    threats: tuple[str | dict[str, Any], ...] = added_option(
        (), "adversary kinds every trained protagonist is also evaluated against, each with a "
        "uniformly random adversary at the bound and a best response trained for "
        "best_response.steps (default block when unset): a kind's name (its default parameters; "
        "force: the environment's own force adversary, or its preset's) or a whole adversary "
        "declaration, e.g. [force, {kind: action, mode: noisy, alpha: 0.1}, observation]; one "
        "entry per kind (docs/threat-models.md)"
    )
    batch_width: PositiveInt | None = added_option(
        None, "evaluate W episodes of each seed at once, the policy called on all K x W rows per "
        "step (finished slots padded), so an episode's numbers do not depend on the others; "
        "unset: one episode per seed at a time. Changes numbers (a W-row product rounds otherwise "
        "than one row, and stochastic noise comes from each episode's own stream). Points whose "
        "policies have no batched act (MixedNE-LD's, CAT's attacked protagonist, random) play "
        "unbatched", le=1024,
    )

    @field_validator("threats")
    @classmethod
    def _one_per_kind(cls, threats):
        kinds = [t if isinstance(t, str) else t.get("kind", "force") for t in threats]
        repeated = sorted({k for k in kinds if kinds.count(k) > 1})
        if repeated:
            raise ValueError(f"one entry per adversary kind; repeated: {', '.join(map(str, repeated))}")
        return threats

    @field_validator("grid")
    @classmethod
    def _distinct(cls, grid: bool | tuple[str, str]) -> bool | tuple[str, str]:
        if isinstance(grid, tuple) and grid[0] == grid[1]:
            raise ValueError(f"the grid needs two different parameters, got {grid[0]!r} twice")
        return grid


class ReportConfig(Params):
    """How results are aggregated and which outputs are written."""

    reference: str = Field(
        "sac",
        description="algorithm label that scores are normalised to (its mean nominal return per "
        "environment) and that the probability of improvement compares against",
    )
    normalise: Literal["nominal", "same-measure"] = added_option(
        "nominal", "what the normalised table divides each measure by: the reference's mean "
        "nominal return (one scale per environment for every measure), or the reference's mean of "
        "the same measure (e.g. sweep mean by the reference's sweep mean: relative robustness)"
    )
    metric: str = Field("iqm", description="the aggregate over seeds shown in the tables (a metric)")
    cvar: float = Field(0.1, gt=0, le=1, description="CVaR level: the worst fraction of points averaged")
    bootstrap: PositiveInt = Field(
        2000, le=1_000_000, description="bootstrap resamples per confidence interval"
    )
    confidence: float = Field(0.95, gt=0, lt=1, description="coverage of the confidence intervals")
    bootstrap_seed: int = Field(0, description="seed of the bootstrap, so reports are reproducible")
    formats: tuple[str, ...] | None = Field(
        None, description="reporters to run, e.g. [markdown, csv] (default: every default reporter)"
    )
    band_min_seeds: PositiveInt = Field(
        5,
        description="learning-curve and sweep bands are bootstrap CIs of the mean from this many "
        "seeds on (and never below the count whose range can reach the confidence: 6 at 95%), the "
        "range over seeds below it",
    )
    interval_min_seeds: PositiveInt = added_option(
        5, "table cells show a bootstrap confidence interval from this many seeds per environment "
        "on, and never below the count whose [min, max] can reach the confidence (6 at 95%: a "
        "percentile bootstrap spans no more than the seeds' range, which covers the median with "
        "1 - 2^(1-n), 87.5% at 4 seeds); below it the estimate with the seeds' range, labelled as "
        "such, and comparisons by an exact rank test with the Hodges-Lehmann shift"
    )
    dpi: PositiveInt = Field(100, le=1200, description="resolution of the figures")
    videos: bool = added_option(
        False, "film each finished trial's final protagonist, nominal and against its own adversary "
        "(one episode, GIF, as `qarl-bench render` does) and show the videos in index.html and "
        "index.md; needs an OpenGL backend (MUJOCO_GL=egl offscreen; without one the videos are "
        "skipped with one line)"
    )


class Suite(Params):
    name: str = Field(description="the suite's name; the default run folder is runs/<name>-<profile>")
    description: str = Field("", description="one line for the report")
    seeds: Annotated[int, Field(ge=1, le=MAX_SEEDS)] | Annotated[
        list[Annotated[NonNegativeInt, Field(le=MAX_SEED)]], Field(max_length=MAX_SEEDS)
    ] = Field(5, description="a count (seeds 0..n-1) or an explicit list")
    budget: BudgetConfig = Field(default_factory=BudgetConfig)
    device: str = Field("cpu", description="torch device for training: cpu, cuda, cuda:1, ...")
    precision: Literal["fp32", "bf16"] = Field("fp32", description="bf16: autocast in the updates")
    seed_batch: Annotated[int, Field(ge=1, le=MAX_SEED_BATCH)] | Literal["auto"] = Field(
        "auto", description="seeds trained together in one process with stacked networks"
    )
    environments: list[Any] = Field(min_length=1, description="presets or declared environments")
    algorithms: list[Any] = Field(min_length=1, description="algorithm names or entries")
    curricula: dict[str, CurriculumEntry] = Field(
        default_factory=dict, description="named curricula that algorithms refer to by label"
    )
    evaluation: dict[str, Any] = Field(default_factory=dict, description="see the evaluation block")
    report: dict[str, Any] = Field(default_factory=dict, description="see the report block")
    include: list[MatrixFilter] = Field(
        default_factory=list, description="keep only trials matching one {environment, algorithm, seed}"
    )
    exclude: list[MatrixFilter] = Field(
        default_factory=list, description="drop trials matching one {environment, algorithm, seed}"
    )
    profiles: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="named overrides of any top-level key, chosen by --profile"
    )

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        problem = name_problem(v)
        if problem:
            raise ValueError(problem)
        return v

    @field_validator("description")
    @classmethod
    def _one_line(cls, v: str) -> str:
        if "\n" in v.strip() or "\r" in v:
            raise ValueError("one line (the report shows it in a heading)")
        return v

    @field_validator("seeds")
    @classmethod
    def _unique_seeds(cls, v: Any) -> Any:
        if isinstance(v, list):
            if not v:
                raise ValueError("at least one seed is needed")
            if len(set(v)) != len(v):
                raise ValueError("seeds must be unique")
        return v

    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


# --------------------------------------------------------------------------------------------------
# Profiles
# --------------------------------------------------------------------------------------------------

DEFAULT_PROFILE = "default"


def environment_id(entry: Any) -> str | None:
    """The id a raw environment entry will have (used by profiles to refer to base entries)."""
    if isinstance(entry, str):
        return entry
    if not isinstance(entry, dict):
        return None
    if entry.get("id"):
        return str(entry["id"])
    if entry.get("preset"):
        return str(entry["preset"])
    if entry.get("dm_control"):
        return str(entry["dm_control"]).replace("/", "-")
    if entry.get("gymnasium"):
        return str(entry["gymnasium"])
    if entry.get("component"):
        task = entry.get("task")
        return f"{entry['component']}-{task}" if task else str(entry["component"])
    return None


def algorithm_id(entry: Any) -> str | None:
    if isinstance(entry, str):
        return entry
    if isinstance(entry, dict):
        return entry.get("label") or entry.get("name")
    return None


def apply_profile(doc: Located, profile: str | None) -> Located:
    """The document with a profile's overrides merged in (dicts merge, lists replace).

    In a profile's ``environments`` / ``algorithms`` lists, a plain string naming an entry of the base
    list refers to that entry (with its settings), so ``environments: [cartpole-swingup]`` selects.
    Positions follow the values: an overridden value points into the profile.
    """
    if profile in (None, DEFAULT_PROFILE):
        return doc
    out = Located(doc.file, copy.deepcopy(doc.data), dict(doc.positions), dict(doc.key_positions))
    overrides = doc.data.get("profiles", {}).get(profile)
    base_prefix: tuple[str | int, ...] = ("profiles", profile)

    def move(src: tuple, dst: tuple) -> None:
        """Positions under ``dst`` now come from ``src`` in the original document."""
        for table_src, table_dst in ((doc.positions, out.positions),
                                     (doc.key_positions, out.key_positions)):
            for p in [p for p in table_dst if p[: len(dst)] == dst]:
                del table_dst[p]
            for p, pos in table_src.items():
                if p[: len(src)] == src:
                    table_dst[dst + p[len(src):]] = pos

    def merge(target: dict, over: dict, src: tuple, dst: tuple) -> None:
        for key, value in over.items():
            if isinstance(value, dict) and isinstance(target.get(key), dict):
                merge(target[key], value, src + (key,), dst + (key,))
                continue
            if key in ("environments", "algorithms") and dst == () and isinstance(value, list):
                value = resolve_refs(key, value, src + (key,))
                target[key] = value
                continue
            target[key] = copy.deepcopy(value)
            move(src + (key,), dst + (key,))

    def resolve_refs(key: str, items: list, src: tuple) -> list:
        ident = environment_id if key == "environments" else algorithm_id
        base = {ident(e): (i, e) for i, e in enumerate(doc.data.get(key, []))}
        result = []
        move(src, (key,))
        for j, item in enumerate(items):
            if isinstance(item, str) and item in base:
                i, entry = base[item]
                result.append(copy.deepcopy(entry))
                move((key, i), (key, j))
            else:
                result.append(copy.deepcopy(item))
        return result

    if isinstance(overrides, dict):
        merge(out.data, overrides, base_prefix, ())
    return out
