"""Suite file -> Plan: validate every block against its owner's model, collect every problem at once.

Each problem is located at FILE:LINE:COL of the value (or key) it is about. Nothing downstream reads the
YAML again: the Plan carries resolved, frozen trials.

The steps, each a function below: the profile is chosen and merged (``apply_profile``); the top level
is validated (``Suite``); each environment is merged with its component's defaults and checked by it
(``resolve_environment``); each algorithm entry becomes one variant per curriculum
(``resolve_algorithm``); the evaluation and report blocks are validated by their models; include /
exclude and the report's names are checked against the suite's ids; the matrix is expanded
(``expand``), each (environment, algorithm) pair's curriculum taking the environment's per-task
settings (``task_curriculum``). ``--set`` overrides (``qarl_bench.suite.overrides``) apply after the
profile. ``validate_file`` does it for every profile of a file.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from qarl_bench.api import (
    BUILTIN_ADVERSARY_KINDS,
    AlgorithmComponent,
    Budget,
    CurriculumComponent,
    EnvironmentComponent,
    EnvironmentDecl,
)
from qarl_bench.errors import Problem, SuiteError, UserError, did_you_mean
from qarl_bench.registry import Registry, build_registry, environment_target
from qarl_bench.suite.checks import algorithm_problems
from qarl_bench.suite.loader import Located, load_file
from qarl_bench.suite.overrides import apply as apply_overrides
from qarl_bench.suite.plan import Plan, Trial, effective_horizon
from qarl_bench.suite.points import env_steps, grid_parameters
from qarl_bench.suite.schema import (
    DEFAULT_PROFILE,
    MAX_SEEDS,
    MAX_TRIALS,
    AlgorithmEntry,
    CurriculumEntry,
    EnvironmentEntry,
    EvaluationConfig,
    MatrixFilter,
    ReportConfig,
    Suite,
    algorithm_id,
    apply_profile,
    environment_id,
    name_problem,
)
from qarl_bench.suite.threats import threat_environment, threat_kind

Loc = tuple[str | int, ...]
M = TypeVar("M", bound=BaseModel)


# --------------------------------------------------------------------------------------------------
# pydantic errors -> located problems
# --------------------------------------------------------------------------------------------------


def _walk(data: Any, loc: tuple) -> tuple[Loc, Any, bool]:
    """The part of a pydantic error location that indexes into ``data`` (union tags dropped)."""
    path: list[str | int] = []
    node = data
    found = True
    for part in loc:
        in_dict = isinstance(node, dict) and part in node
        in_list = isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        if in_dict or in_list:
            path.append(part)
            node = node[part]
        elif isinstance(node, dict) and part in BUILTIN_ADVERSARY_KINDS + ("plugin",) \
                and part in (node.get("kind", "force"), "plugin"):
            continue  # the tag of a kind-discriminated union (an adversary's kind)
        elif isinstance(node, dict) and isinstance(part, str) and not part.startswith(
            ("function-", "list[", "dict[", "tuple[", "literal[")
        ) and part not in ("str", "int", "float", "bool", "none", "is-instance"):
            path.append(part)
            found = False
            break
    return tuple(path), node, found


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def pydantic_problems(
    doc: Located, exc: ValidationError, data: Any, prefix: Loc, model: type[BaseModel] | None = None
) -> list[Problem]:
    """Map a pydantic error to located, actionable problems (unknown keys with a did-you-mean)."""
    problems: list[Problem] = []
    unions: dict[Loc, int] = {}
    for err in exc.errors():
        loc, value, found = _walk(data, tuple(err["loc"]))
        full = prefix + loc
        kind = err["type"]
        if kind == "extra_forbidden":
            key = loc[-1] if loc else "?"
            parent_model = _model_at(model, loc[:-1]) if model else None
            allowed = sorted(parent_model.model_fields) if parent_model else []
            hint = did_you_mean(str(key), allowed)
            expected = f"; expected one of: {', '.join(allowed)}" if allowed and not hint else ""
            problems.append(doc.problem(full, f"unknown key {key!r}{hint}{expected}", key=True))
        elif kind == "missing":
            key = loc[-1] if loc and not found else err["loc"][-1]
            where = full[:-1] if not found else full
            problems.append(doc.problem(where, f"missing required key {key!r}"))
        else:
            field_name = ".".join(str(p) for p in loc) or "value"
            msg = err["msg"]
            if msg.startswith("Value error, "):
                msg = msg[len("Value error, "):]
            shown = f" (got {_describe(value)})" if found and not isinstance(value, dict | list) else ""
            other = unions.get(full)
            if other is not None:  # one line per value: the branches of a union read as "or"
                problems[other] = doc.problem(full, problems[other].message.removesuffix(shown)
                                              + f"; or {msg}{shown}")
                continue
            unions[full] = len(problems)
            problems.append(doc.problem(full, f"{field_name}: {msg}{shown}"))
    return problems


def _model_at(model: type[BaseModel] | None, loc: Loc) -> type[BaseModel] | None:
    """The nested pydantic model a location points into, where it can be followed."""
    current = model
    for part in loc:
        if current is None or isinstance(part, int):
            continue
        info = current.model_fields.get(part)
        if info is None:
            return None
        current = _first_model(info.annotation)
    return current


def _first_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _first_model(arg)
        if found is not None:
            return found
    return None


# --------------------------------------------------------------------------------------------------
# What every step shares: the document, the registry, the problems found so far
# --------------------------------------------------------------------------------------------------


@dataclass
class Scope:
    """One document being resolved. ``known_environments`` / ``known_algorithms``: the ids and labels
    the suite itself declares (before any profile), offered in did-you-means and accepted by filters.
    ``task_curricula``: environment id -> its per-task curriculum settings and their location;
    ``max_rewards``: environment id -> its largest reward per step (None: unknown)."""

    doc: Located
    registry: Registry
    curricula: Mapping[str, Any] = field(default_factory=dict)
    known_environments: tuple[str, ...] = ()
    known_algorithms: tuple[str, ...] = ()
    known_seeds: tuple[int, ...] = ()
    task_curricula: dict[str, tuple[Any, Loc]] = field(default_factory=dict)
    max_rewards: dict[str, float | None] = field(default_factory=dict)
    threats: dict[str, list[dict[str, Any]]] = field(default_factory=dict)  # env id -> resolved
    components: dict[str, EnvironmentComponent] = field(default_factory=dict)  # env id -> its own
    problems: list[Problem] = field(default_factory=list)
    warnings: list[Problem] = field(default_factory=list)

    def fail(self, path: Loc, message: str, key: bool = False) -> None:
        self.problems.append(self.doc.problem(path, message, key))

    def warn(self, path: Loc, message: str) -> None:
        """A located warning: the suite is valid and runs, but probably not as its author meant."""
        self.warnings.append(self.doc.problem(path, "warning: " + message))

    def validate(self, model: type[M], data: Any, path: Loc) -> M | None:
        try:
            return model.model_validate(data)
        except ValidationError as exc:
            self.problems.extend(pydantic_problems(self.doc, exc, data, path, model))
            return None

    def params(self, model: type[BaseModel], data: Any, path: Loc) -> dict[str, Any] | None:
        validated = self.validate(model, data, path)
        return None if validated is None else validated.model_dump(mode="json")


def _unknown(what: str, name: str, known: list[str], listing: bool = True) -> str:
    hint = did_you_mean(name, known)
    return f"unknown {what} {name!r}{hint}" + (f"; known: {', '.join(sorted(known))}" if listing else "")


# --------------------------------------------------------------------------------------------------
# Environments
# --------------------------------------------------------------------------------------------------


def _source(entry: EnvironmentEntry) -> tuple[str, str, str | None]:
    """(component name, the key that names it, task) of an environment entry."""
    if entry.preset:
        return entry.preset, "preset", None
    if entry.dm_control:
        return "dm_control", "dm_control", entry.dm_control
    if entry.gymnasium:
        return "gymnasium", "gymnasium", entry.gymnasium
    return str(entry.component), "component", entry.task


def merge_environment(component: EnvironmentComponent, entry: EnvironmentEntry, data: dict,
                      task: str | None) -> dict[str, Any]:
    """The component's defaults overridden key by key by the suite's entry (a partial decl)."""
    merged: dict[str, Any] = copy.deepcopy(dict(component.defaults))
    merged.setdefault("component", component.name)
    if task is not None:
        merged["task"] = task
    merged["id"] = entry.id or environment_id(data)
    if entry.adversary is False:
        merged["adversary"] = None
    elif entry.adversary is not None:
        merged["adversary"] = entry.adversary
    if entry.robustness is not None:
        robustness = dict(merged.get("robustness") or {})
        for key, value in entry.robustness.items():
            if value is None:
                robustness.pop(key, None)
            elif isinstance(value, dict) and isinstance(robustness.get(key), dict) and "kind" not in value:
                robustness[key] = {**robustness[key], **value}  # e.g. {points: 5}
            else:
                robustness[key] = value
        merged["robustness"] = robustness
    for key in ("horizon", "gamma"):
        if getattr(entry, key) is not None:
            merged[key] = getattr(entry, key)
    if entry.options:
        merged["options"] = {**merged.get("options", {}), **entry.options}
    return merged


def adversary_kind_known(scope: Scope, adversary: Any, path: Loc) -> bool:
    """False (after a located error) when ``adversary`` names an unregistered kind or does not fit
    its plugin kind's params model; the built-in kinds are checked by EnvironmentDecl itself."""
    if not isinstance(adversary, dict) or "kind" not in adversary:
        return True
    kind = adversary["kind"]
    known = scope.registry.names("adversary")
    component = scope.registry.find("adversary", kind) if isinstance(kind, str) else None
    if component is None:
        scope.fail(path + ("adversary", "kind"),
                   f"unknown adversary kind {kind!r}{did_you_mean(str(kind), known)}; known: "
                   + ", ".join(known) + scope.registry.missing("adversary", str(kind)))
        return False
    if kind in BUILTIN_ADVERSARY_KINDS:
        return True
    return scope.validate(component.params, adversary, path + ("adversary",)) is not None


def resolve_environment(scope: Scope, index: int, raw: Any) -> EnvironmentDecl | None:
    path: Loc = ("environments", index)
    data = {"preset": raw} if isinstance(raw, str) else raw
    if not isinstance(data, dict):
        scope.fail(path, "an environment is a preset name or a mapping (preset:, dm_control:, ...)")
        return None
    entry = scope.validate(EnvironmentEntry, data, path)
    if entry is None:
        return None
    name, source_key, task = _source(entry)
    component: EnvironmentComponent | None = scope.registry.find("environment", name)
    if component is None:
        known = scope.registry.names("environment")
        own = [i for i in scope.known_environments if i != name] if isinstance(raw, str) else []
        offered = [*own, *known]
        where = path if isinstance(raw, str) else path + (source_key,)
        scope.fail(where, f"unknown environment {name!r}{did_you_mean(name, offered)}"
                          f"; see `qarl-bench plugins` for the {len(known)} registered"
                          f"{scope.registry.missing('environment', name)}")
        return None
    try:
        target = environment_target(scope.registry, component)
    except UserError as exc:
        scope.fail(path if isinstance(raw, str) else path + (source_key,), str(exc))
        return None
    merged = merge_environment(component, entry, data, task)
    merged["component"] = target.component  # who builds it: the plugin's own build, or the backend
    if not adversary_kind_known(scope, merged.get("adversary"), path):
        return None
    decl = scope.validate(EnvironmentDecl, merged, path)
    if decl is not None:
        scope.components[decl.id] = component
        if entry.curriculum is not None:
            scope.task_curricula[decl.id] = (entry.curriculum, path + ("curriculum",))
        bound = target.max_reward_per_step
        scope.max_rewards[decl.id] = bound(decl) if bound is not None else None
    if decl is None or target.validate is None:
        return decl
    try:
        issues = target.validate(decl)
    except Exception as exc:  # the plugin boundary: a broken validator is its component's fault
        scope.fail(path, f"environment {name!r} could not be checked: {type(exc).__name__}: {exc}")
        return None
    for sub, message in issues:
        scope.fail(path + tuple(sub), message, key=bool(sub) and sub[0] == "adversary")
    return None if issues else decl


# --------------------------------------------------------------------------------------------------
# Curricula and algorithms
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CurriculumVariant:
    """A resolved curriculum of an algorithm entry (name None: the algorithm takes none). ``given``:
    where each parameter the suite set is written (the rest are the component's defaults)."""

    name: str | None
    label: str
    params: Mapping[str, Any]
    given: Mapping[str, Loc] = field(default_factory=dict)
    component: CurriculumComponent | None = None


NO_CURRICULUM = CurriculumVariant(None, "", {})


@dataclass(frozen=True)
class AlgorithmVariant:
    """One algorithm entry with one of its curricula: what a trial trains, less the environment."""

    name: str
    label: str
    params: dict[str, Any]
    curriculum: CurriculumVariant
    component: AlgorithmComponent
    environments: tuple[str, ...] | None
    path: Loc


def resolve_curriculum(scope: Scope, ref: Any, path: Loc) -> CurriculumVariant | None:
    """A curriculum given by name, by a label of the suite's ``curricula:``, or inline."""
    label: str | None = None
    if isinstance(ref, str):
        label = ref
        if ref in scope.curricula:
            ref, path = scope.curricula[ref], ("curricula", ref)
        else:
            ref = {"name": ref}
    entry = scope.validate(CurriculumEntry, ref, path)
    if entry is None:
        return None
    component = scope.registry.find("curriculum", entry.name)
    if component is None:
        known = scope.registry.names("curriculum") + list(scope.curricula)
        where = path + ("name",) if isinstance(ref, dict) and "name" in ref else path
        scope.fail(where, _unknown("curriculum", entry.name, known)
                   + scope.registry.missing("curriculum", entry.name))
        return None
    inline = isinstance(ref, dict) and "params" not in ref
    params = scope.params(component.params, entry.params, path if inline else path + ("params",))
    if params is None:
        return None
    given = {key: path + (key,) if path + (key,) in scope.doc.positions else path + ("params", key)
             for key in entry.params}
    return CurriculumVariant(entry.name, entry.label or label or entry.name, params, given, component)


def resolve_algorithm(scope: Scope, index: int, raw: Any) -> list[AlgorithmVariant]:
    """An algorithm entry: one variant per curriculum it lists (one when it lists none)."""
    path: Loc = ("algorithms", index)
    data = {"name": raw} if isinstance(raw, str) else raw
    if not isinstance(data, dict):
        scope.fail(path, "an algorithm is a name or a mapping (name:, params:, curriculum:)")
        return []
    entry = scope.validate(AlgorithmEntry, data, path)
    if entry is None:
        return []
    component: AlgorithmComponent | None = scope.registry.find("algorithm", entry.name)
    if component is None:
        known = scope.registry.names("algorithm")
        own = [i for i in scope.known_algorithms if i != entry.name] if isinstance(raw, str) else []
        offered = [*own, *known]
        where = path if isinstance(raw, str) else path + ("name",)
        scope.fail(where, f"unknown algorithm {entry.name!r}{did_you_mean(entry.name, offered)}; "
                          f"known: {', '.join(known)}{scope.registry.missing('algorithm', entry.name)}")
        return []
    params = scope.params(component.params, entry.params, path + ("params",))
    caps = component.capabilities
    refs = entry.curriculum
    if refs is not None and not caps.uses_curriculum:
        scope.fail(path + ("curriculum",), f"algorithm {entry.name!r} takes no curriculum")
        return []
    if refs is None and caps.uses_curriculum and caps.default_curriculum:
        refs = caps.default_curriculum
    if refs is None and caps.curriculum_required:
        scope.fail(path, f"algorithm {entry.name!r} needs a curriculum (curriculum: NAME)")
        return []
    many = isinstance(refs, list)
    ref_list = refs if isinstance(refs, list) else ([refs] if refs is not None else [])
    curricula = [
        resolve_curriculum(scope, ref.model_dump() if isinstance(ref, CurriculumEntry) else ref,
                           path + ("curriculum", j) if many else path + ("curriculum",))
        for j, ref in enumerate(ref_list)
    ] or [NO_CURRICULUM]
    if params is None or any(c is None for c in curricula):
        return []
    base = entry.label or entry.name
    out = []
    for curriculum in curricula:
        assert curriculum is not None
        plain = curriculum.name is None or not many and (
            bool(entry.label) or curriculum.name == caps.default_curriculum)
        out.append(AlgorithmVariant(
            name=entry.name, label=base if plain else f"{base}[{curriculum.label}]", params=params,
            curriculum=curriculum, component=component,
            environments=None if entry.environments is None else tuple(entry.environments), path=path,
        ))
    return out


# --------------------------------------------------------------------------------------------------
# Cross-checks: profiles, filters, report
# --------------------------------------------------------------------------------------------------


def check_profiles(scope: Scope, data: dict) -> None:
    """Profile names name folders (like ``name:``); a profile overrides top-level keys only."""
    profiles = data.get("profiles")
    if not isinstance(profiles, dict):
        return
    for name, body in profiles.items():
        problem = name_problem(name)
        if name == DEFAULT_PROFILE:
            problem = f"{DEFAULT_PROFILE!r} is the suite without a profile; name this one otherwise"
        if problem:
            scope.fail(("profiles", name), f"profile name {name!r}: {problem}", key=True)
        if isinstance(body, dict):
            for k in body:
                if k not in Suite.model_fields or k == "profiles":
                    scope.fail(("profiles", name, k), f"unknown key {k!r} in profile {name!r}"
                               f"{did_you_mean(k, Suite.model_fields)}", key=True)


def check_filters(scope: Scope, suite: Suite, env_ids: list[str], labels: list[str]) -> None:
    """Every name in include / exclude is one the suite declares (a typo would be silently ignored)."""
    seeds = sorted({*suite.seed_list(), *scope.known_seeds})
    known_envs = sorted({*env_ids, *scope.known_environments})
    known_algos = sorted({*labels, *scope.known_algorithms})
    for key in ("include", "exclude"):
        for i, flt in enumerate(getattr(suite, key)):
            for what, known, kind in ((flt.environment, known_envs, "environment"),
                                      (flt.algorithm, known_algos, "algorithm"),
                                      (flt.seed, seeds, "seed")):
                values = what if isinstance(what, list) else [] if what is None else [what]
                for j, value in enumerate(values):
                    if value in known:
                        continue
                    where: Loc = (key, i, kind, j) if isinstance(what, list) else (key, i, kind)
                    if kind == "seed":
                        scope.fail(where, f"{key}: seed {value} is not one of the suite's seeds")
                    else:
                        scope.fail(where, f"{key}: " + _unknown(
                            kind, str(value), [str(k) for k in known], listing=len(known) <= 12))


def check_report(scope: Scope, report: ReportConfig, written: dict, labels: list[str]) -> None:
    """The report's reference, metric and formats name things that exist."""
    if "reference" in written and report.reference not in labels:
        scope.fail(("report", "reference"),
                   "report.reference: " + _unknown("algorithm label", report.reference, labels))
    if report.metric not in scope.registry.names("metric"):
        scope.fail(("report", "metric"),
                   "report.metric: " + _unknown("metric", report.metric, scope.registry.names("metric")))
    reporters = scope.registry.names("reporter")
    for j, name in enumerate(report.formats or ()):
        if name not in reporters:
            scope.fail(("report", "formats", j), "report.formats: " + _unknown("reporter", name, reporters))


def selected(suite: Suite, env: str, algo: str, seed: int) -> bool:
    def match(f: Any, value: Any) -> bool:
        return f is None or value == f or (isinstance(f, list) and value in f)

    def hit(flt: MatrixFilter) -> bool:
        return match(flt.environment, env) and match(flt.algorithm, algo) and match(flt.seed, seed)

    if suite.include and not any(hit(f) for f in suite.include):
        return False
    return not any(hit(f) for f in suite.exclude)


# --------------------------------------------------------------------------------------------------
# The matrix
# --------------------------------------------------------------------------------------------------


def estimate(component: AlgorithmComponent, params: dict, budget: Budget, env: EnvironmentDecl,
             eval_env_steps: int = 0) -> dict[str, int]:
    """Training env steps and gradient updates of one trial. A SAC-family learner (params with
    ``learning_starts`` and ``update_every``) updates only once its buffer holds ``learning_starts``
    transitions, then every ``update_every``-th stored one; each phase's player learns from its own."""
    caps = component.capabilities
    horizon = effective_horizon(env, budget)
    phases = caps.phases_per_iteration
    steps = budget.iterations * phases * budget.episodes_per_phase * horizon
    p = component.params.model_validate(params)  # validated already: the algorithm's own model
    starts, every = getattr(p, "learning_starts", None), getattr(p, "update_every", None)
    if isinstance(starts, int) and isinstance(every, int):
        per_player = steps // phases
        due = max(0, per_player // every - (starts - 1) // every)
        updates = phases * due * int(getattr(p, "gradient_steps", 1))
    else:
        rate = caps.updates_per_env_step
        if component.update_rate is not None:
            rate = component.update_rate(p)
        updates = int(steps * rate)
    return {"env_steps": int(steps), "updates": int(updates), "eval_env_steps": eval_env_steps}


def _pairs(scope: Scope, envs: list[EnvironmentDecl], algos: list[AlgorithmVariant]
           ) -> list[tuple[EnvironmentDecl, AlgorithmVariant]]:
    """The (environment, algorithm variant) pairs a suite trains, each checked once."""
    owner: set[tuple[str, str]] = set()
    pairs = []
    for env in envs:
        for algo in algos:
            if algo.environments is not None and env.id not in algo.environments:
                continue
            if (env.id, algo.label) in owner:
                scope.fail(algo.path, f"two algorithm entries give environment {env.id!r} the "
                                      f"label {algo.label!r}: give one a label:")
                continue
            owner.add((env.id, algo.label))
            if algo.component.capabilities.needs_adversary and env.adversary is None:
                scope.fail(algo.path, f"algorithm {algo.name!r} needs an adversary, but "
                                      f"environment {env.id!r} declares none (adversary:)")
                continue
            refused = adversary_refusal(scope, algo.component, env)
            if refused:
                scope.fail(algo.path, f"algorithm {algo.name!r} cannot train against environment "
                                      f"{env.id!r}'s adversary: {refused}")
                continue
            pair_problems = algorithm_problems(algo.component, algo.params, env)
            for sub, message in pair_problems:
                where = algo.path + ("params", *sub)
                scope.fail(where, message, key=where in scope.doc.key_positions)
            if pair_problems:
                continue
            pairs.append((env, algo))
    return pairs


def adversary_refusal(scope: Scope, component: AlgorithmComponent, env: EnvironmentDecl) -> str:
    """Why an algorithm that trains against the environment's adversary cannot train against its
    kind ('' when it can)."""
    caps = component.capabilities
    if not caps.needs_adversary or env.adversary is None:
        return ""
    kind = env.adversary.kind
    if caps.adversary_kinds is not None and kind not in caps.adversary_kinds:
        return f"kind {kind!r} is not one of its kinds ({', '.join(caps.adversary_kinds)})"
    if caps.scalable_adversary:
        kind_component = scope.registry.find("adversary", kind)
        if kind_component is not None and not kind_component.scalable:
            scalable = [n for n in scope.registry.names("adversary")
                        if scope.registry.get("adversary", n).scalable]
            return (f"its curriculum scales the adversary's bound, which kind {kind!r} has not "
                    f"(kinds it trains against: {', '.join(scalable)})")
    return ""


def return_bound(scope: Scope, env: EnvironmentDecl, budget: Budget) -> float | None:
    """sum_{t < H} gamma^t * (largest reward per step), or None where the reward bound is unknown."""
    reward = scope.max_rewards.get(env.id)
    if reward is None:
        return None
    horizon, gamma = effective_horizon(env, budget), env.gamma
    steps = horizon if gamma == 1 else (1 - gamma ** horizon) / (1 - gamma)
    return reward * steps


def task_curriculum(scope: Scope, env: EnvironmentDecl, algo: AlgorithmVariant,
                    budget: Budget) -> dict[str, Any] | None:
    """The curriculum parameters of one (environment, algorithm): the environment's per-task
    settings (``curriculum: {xi: ...}``) fill every parameter the curriculum's own entry left
    unset. Warns when the threshold xi is out of the environment's reach."""
    curriculum = algo.curriculum
    cparams, component = dict(curriculum.params), curriculum.component
    if component is None:
        return cparams
    given: dict[str, Loc] = dict(curriculum.given)
    settings, at = scope.task_curricula.get(env.id, (None, ()))
    if settings is not None:
        fields = component.params.model_fields
        overrides = {k: v for k, v in settings.model_dump(exclude_none=True).items()
                     if k in fields and k not in given}
        if overrides:
            validated = scope.params(component.params, {**cparams, **overrides}, at)
            if validated is None:
                return None
            cparams = validated
            given.update({k: at + (k,) for k in overrides})
    xi = cparams.get("xi")
    bound = return_bound(scope, env, budget)
    if isinstance(xi, int | float) and bound is not None and xi > bound:
        horizon = effective_horizon(env, budget)
        scope.warn(given.get("xi", algo.path),
                   f"xi = {xi:g} of curriculum {curriculum.name!r} on {env.id!r} exceeds the largest "
                   f"discounted return the environment can pay, {bound:.4g} ({scope.max_rewards[env.id]:g} "
                   f"per step over {horizon} steps at gamma {env.gamma:g}): the teacher will never move")
    return cparams


def expand(scope: Scope, profile: str, suite: Suite, pairs: list[tuple[EnvironmentDecl, AlgorithmVariant]],
           evaluation: EvaluationConfig, report: ReportConfig) -> list[Trial]:
    seeds = suite.seed_list()
    budget = Budget(**suite.budget.model_dump(exclude={"timeout"}))  # its timeout is no part of the id
    cfg = evaluation.model_dump(mode="json")
    env_evaluations: dict[str, EvaluationConfig] = {}
    if len(pairs) * len(seeds) > MAX_TRIALS:
        scope.fail(("seeds",), f"the suite has {len(pairs)} configurations x {len(seeds)} seeds, more "
                               f"than {MAX_TRIALS} trials: split it, or use fewer seeds")
        return []
    eval_steps: dict[tuple[str, bool], int] = {}
    trials = []
    for env, algo in pairs:
        adversary = algo.component.capabilities.needs_adversary
        if (env.id, adversary) not in eval_steps:
            eval_steps[env.id, adversary] = env_steps(env, evaluation, effective_horizon(env, budget),
                                                      adversary)
        cost = estimate(algo.component, algo.params, budget, env, eval_steps[env.id, adversary])
        env_cfg = env_evaluations.get(env.id)
        if env_cfg is None:
            env_cfg = evaluation
            if evaluation.threats:  # each entry resolved for this environment (force: its bodies)
                env_cfg = EvaluationConfig.model_validate({**cfg, "threats": scope.threats[env.id]})
            env_evaluations[env.id] = env_cfg
        cparams = task_curriculum(scope, env, algo, budget)
        if cparams is None:
            continue
        for seed in seeds:
            if not selected(suite, env.id, algo.label, seed):
                continue
            trials.append(Trial(
                suite=suite.name, profile=profile, environment=env, algorithm=algo.name,
                algorithm_label=algo.label, params=algo.params, curriculum=algo.curriculum.name,
                curriculum_label=algo.curriculum.label,
                curriculum_params=cparams, seed=seed, budget=budget,
                precision=suite.precision, device=suite.device, seed_batch=suite.seed_batch,
                evaluation=env_cfg, report=report, timeout=suite.budget.timeout, estimate=cost,
            ))
    return trials


def check_threats(scope: Scope, envs: list[EnvironmentDecl], evaluation: EvaluationConfig) -> bool:
    """Resolve ``evaluation.threats`` for every environment (into ``scope.threats``): each entry's
    kind is registered and its declaration fits the task (validated as the environment's own)."""
    ok = True
    known = scope.registry.names("adversary")
    for i, entry in enumerate(evaluation.threats):
        kind = threat_kind(entry)
        if kind not in known:
            scope.fail(("evaluation", "threats", i), f"unknown adversary kind {kind!r}"
                       f"{did_you_mean(kind, known)}; known: {', '.join(known)}")
            ok = False
    if not ok:
        return False
    for env in envs:
        component = scope.components.get(env.id)
        resolved = []
        for i, entry in enumerate(evaluation.threats):
            where: Loc = ("evaluation", "threats", i)
            try:
                decl = threat_environment(entry, env, component.defaults if component else None)
            except ValueError as exc:
                scope.fail(where, f"for environment {env.id!r}: {exc}")
                ok = False
                continue
            problems = component.validate(decl) if component and component.validate else []
            for sub, message in problems:
                if sub[:1] == ("adversary",):
                    scope.fail(where, f"for environment {env.id!r}: {'.'.join(map(str, sub[1:]))}: "
                                      f"{message}")
                    ok = False
            resolved.append({"kind": threat_kind(entry),
                             **decl.adversary.model_dump(mode="json")})
        scope.threats[env.id] = resolved
    return ok


def check_grids(scope: Scope, envs: list[EnvironmentDecl], evaluation: EvaluationConfig) -> bool:
    """An evaluation grid that names parameters an environment lacks is a problem, once per environment."""
    ok = True
    for env in envs:
        try:
            grid_parameters(env, evaluation)
        except UserError as exc:
            written = scope.doc.data.get("evaluation", {})
            key = ("evaluation", "grid") if "grid" in written else ("evaluation",)
            scope.fail(key, str(exc))  # names the environment
            ok = False
    return ok


# --------------------------------------------------------------------------------------------------
# A whole document
# --------------------------------------------------------------------------------------------------


def _base_scope(doc: Located, base: dict, registry: Registry) -> Scope:
    """A scope that knows the environment ids, algorithm labels and seeds of the suite's own lists."""
    def ids(key: str, ident: Any) -> tuple[str, ...]:
        items = base.get(key)
        found = [ident(e) for e in items] if isinstance(items, list) else []
        return tuple(sorted({str(i) for i in found if i}))

    seeds = base.get("seeds", [])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = range(min(seeds, MAX_SEEDS))
    known_seeds = tuple(s for s in seeds if isinstance(s, int)) if isinstance(seeds, list | range) else ()
    return Scope(doc, registry, known_environments=ids("environments", environment_id),
                 known_algorithms=ids("algorithms", algorithm_id), known_seeds=known_seeds)


def _profile_names(data: dict) -> list[str]:
    profiles = data.get("profiles")
    return [str(p) for p in profiles] if isinstance(profiles, dict) else []


def _check_entries(scope: Scope, data: dict) -> None:
    """After a broken top level, still check the entries, so every problem shows at once."""
    curricula = data.get("curricula")
    scope.curricula = curricula if isinstance(curricula, dict) else {}
    environments, algorithms = data.get("environments"), data.get("algorithms")
    for i, item in enumerate(environments if isinstance(environments, list) else []):
        resolve_environment(scope, i, item)
    for i, item in enumerate(algorithms if isinstance(algorithms, list) else []):
        resolve_algorithm(scope, i, item)


def resolve_document(doc: Located, profile: str | None, registry: Registry,
                     overrides: Sequence[str] = ()) -> Plan:
    """One profile of a loaded suite, then ``--set`` overrides -> Plan. Raises SuiteError listing every
    problem."""
    profile = profile or DEFAULT_PROFILE
    base = doc.data
    if profile != DEFAULT_PROFILE and profile not in _profile_names(base):
        known = _profile_names(base)
        where: Loc = ("profiles",) if "profiles" in base else ()
        raise SuiteError([doc.problem(where, f"unknown profile {profile!r}{did_you_mean(profile, known)}"
                                             f"; known: {', '.join(known) or 'none'}", key=True)])
    doc = apply_overrides(apply_profile(doc, profile), overrides)
    scope = _base_scope(doc, base, registry)
    data = doc.data
    suite = scope.validate(Suite, data, ())
    check_profiles(scope, data)
    if suite is None:
        _check_entries(scope, data)
        raise SuiteError(scope.problems)
    scope.curricula = {k: v.model_dump() for k, v in suite.curricula.items()}
    resolved_envs = [resolve_environment(scope, i, e) for i, e in enumerate(suite.environments)]
    envs: list[EnvironmentDecl] = []
    for i, env in enumerate(resolved_envs):
        if env is not None and any(e.id == env.id for e in envs):
            scope.fail(("environments", i), f"two environments share the id {env.id!r}: give one an id:")
        elif env is not None:
            envs.append(env)
    ids = [e.id for e in envs]
    algos = [a for i, e in enumerate(suite.algorithms) for a in resolve_algorithm(scope, i, e)]
    labels = sorted({a.label for a in algos})
    for algo in algos:
        for j, name in enumerate(algo.environments or ()):
            if name not in ids:
                scope.fail(algo.path + ("environments", j),
                           f"no environment has the id {name!r}{did_you_mean(name, ids)}")
    evaluation = scope.validate(EvaluationConfig, suite.evaluation, ("evaluation",))
    report = scope.validate(ReportConfig, suite.report, ("report",))
    if report is not None:
        check_report(scope, report, suite.report, labels)
    check_filters(scope, suite, ids, labels)
    pairs = _pairs(scope, envs, algos)
    trials: list[Trial] = []
    if evaluation is not None and report is not None and check_grids(scope, envs, evaluation) \
            and check_threats(scope, envs, evaluation):
        trials = expand(scope, profile, suite, pairs, evaluation, report)
    if scope.problems:
        raise SuiteError(scope.problems)
    if not trials:
        where = ("include",) if suite.include else ("exclude",) if suite.exclude else ()
        raise SuiteError([doc.problem(where, "the suite selects no trial (check include/exclude)",
                                      key=True)])
    resolved = suite.model_dump(mode="json", exclude={"profiles"})
    warnings = tuple(sorted(set(scope.warnings), key=lambda p: (p.file, p.line, p.col, p.message)))
    return Plan(suite=suite.name, profile=profile, file=doc.file, file_hash=_file_hash(doc.file),
                resolved=resolved, trials=tuple(trials), overrides=tuple(overrides), warnings=warnings)


def _file_hash(file: str) -> str:
    try:
        return hashlib.sha256(Path(file).read_bytes()).hexdigest()
    except OSError:
        return ""


def resolve_file(path: str | Path, profile: str | None = None,
                 registry: Registry | None = None, overrides: Sequence[str] = ()) -> Plan:
    """Load, validate and expand one profile of a suite file. Raises SuiteError listing every problem.
    ``overrides``: ``KEY=VALUE`` texts applied after the profile (see ``qarl_bench.suite.overrides``).
    ``registry``: the components the suite names; a script's call without one builds it here, from
    every plugin source (``build_registry``)."""
    if registry is None:
        registry = build_registry()
    return resolve_document(load_file(path), profile, registry, overrides)


def validate_file(path: str | Path, registry: Registry, overrides: Sequence[str] = ()) -> list[Plan]:
    """Every profile of a suite file (the default first), or a SuiteError with every problem of all.

    A problem of the suite without a profile is reported once; one that only a profile has says which
    (and is left out where an earlier profile already reported a problem at the same place).
    """
    doc = load_file(path)
    plans: list[Plan] = []
    problems: list[Problem] = []
    seen: set[tuple[str, int, int]] = set()
    for profile in [DEFAULT_PROFILE, *_profile_names(doc.data)]:
        try:
            plans.append(resolve_document(doc, profile, registry, overrides))
        except SuiteError as exc:
            fresh = [p for p in exc.problems if (p.file, p.line, p.col) not in seen]
            seen.update((p.file, p.line, p.col) for p in fresh)
            for p in fresh:
                problems.append(p if profile == DEFAULT_PROFILE else
                                Problem(p.file, p.line, p.col, f"profile {profile!r}: {p.message}"))
    if problems:
        raise SuiteError(problems)
    return plans
