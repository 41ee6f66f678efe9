"""Suite file -> Plan: validate every block against its owner's model, collect every problem at once.

Each problem is located at FILE:LINE:COL of the value (or key) it is about. Nothing downstream reads the
YAML again: the Plan carries resolved, frozen trials.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from qarl_bench.api import EnvironmentDecl
from qarl_bench.errors import Problem, SuiteError, did_you_mean
from qarl_bench.registry import Registry, default_registry
from qarl_bench.suite.loader import Located, load_file
from qarl_bench.suite.overrides import apply as apply_overrides
from qarl_bench.suite.plan import Plan, Trial
from qarl_bench.suite.schema import (
    DEFAULT_PROFILE,
    AlgorithmEntry,
    CurriculumEntry,
    EnvironmentEntry,
    Suite,
    apply_profile,
    environment_id,
)

Loc = tuple[str | int, ...]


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
            field = ".".join(str(p) for p in loc) or "value"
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
            problems.append(doc.problem(full, f"{field}: {msg}{shown}"))
    return problems


def _model_at(model: type[BaseModel] | None, loc: Loc) -> type[BaseModel] | None:
    """The nested pydantic model a location points into, where it can be followed."""
    current = model
    for part in loc:
        if current is None or isinstance(part, int):
            continue
        field = current.model_fields.get(part)
        if field is None:
            return None
        current = _first_model(field.annotation)
    return current


def _first_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _first_model(arg)
        if found is not None:
            return found
    return None


def _validate(
    doc: Located, model: type[BaseModel], data: Any, prefix: Loc, problems: list[Problem]
) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems.extend(pydantic_problems(doc, exc, data, prefix, model))
        return None


# --------------------------------------------------------------------------------------------------


class Resolver:
    def __init__(self, doc: Located, profile: str | None, registry: Registry,
                 overrides: Sequence[str] = ()):
        self.overrides = tuple(overrides)
        self.doc = doc
        self.profile = profile or DEFAULT_PROFILE
        self.registry = registry
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []
        # environment id -> (its per-task curriculum settings, their location); its reward bound
        self.env_curricula: dict[str, tuple[Any, Loc]] = {}
        self.max_rewards: dict[str, float | None] = {}

    def fail(self, path: Loc, message: str, key: bool = False) -> None:
        self.problems.append(self.doc.problem(path, message, key))

    def warn(self, path: Loc, message: str) -> None:
        """A located warning: the suite is valid and runs, but probably not as its author meant."""
        self.warnings.append(self.doc.problem(path, "warning: " + message))

    # --- environments ------------------------------------------------------------------------------
    def environment(self, index: int, raw: Any) -> EnvironmentDecl | None:
        path: Loc = ("environments", index)
        data = {"preset": raw} if isinstance(raw, str) else raw
        if not isinstance(data, dict):
            self.fail(path, "an environment is a preset name or a mapping (preset:, dm_control:, ...)")
            return None
        entry = _validate(self.doc, EnvironmentEntry, data, path, self.problems)
        if entry is None:
            return None
        if entry.preset:
            name, source_key, task = entry.preset, "preset", None
        elif entry.dm_control:
            name, source_key, task = "dm_control", "dm_control", entry.dm_control
        elif entry.gymnasium:
            name, source_key, task = "gymnasium", "gymnasium", entry.gymnasium
        else:
            name, source_key, task = entry.component, "component", entry.task
        component = self.registry.find("environment", name)
        if component is None:
            known = self.registry.names("environment")
            where = path if isinstance(raw, str) else path + (source_key,)
            self.fail(where, f"unknown environment {name!r}{did_you_mean(name, known)}"
                             f"; see `qarl-bench plugins` for the {len(known)} registered")
            return None
        merged: dict[str, Any] = copy.deepcopy(dict(component.defaults))
        merged.setdefault("component", name)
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
                elif isinstance(value, dict) and isinstance(robustness.get(key), dict) \
                        and "kind" not in value:
                    robustness[key] = {**robustness[key], **value}  # e.g. {points: 5}
                else:
                    robustness[key] = value
            merged["robustness"] = robustness
        for key in ("horizon", "gamma"):
            if getattr(entry, key) is not None:
                merged[key] = getattr(entry, key)
        if entry.options:
            merged["options"] = {**merged.get("options", {}), **entry.options}
        decl = _validate(self.doc, EnvironmentDecl, merged, path, self.problems)
        if decl is not None:
            if entry.curriculum is not None:
                self.env_curricula[decl.id] = (entry.curriculum, path + ("curriculum",))
            bound = component.max_reward_per_step
            self.max_rewards[decl.id] = bound(decl) if bound is not None else None
        if decl is None or component.validate is None:
            return decl
        try:
            issues = component.validate(decl)
        except Exception as exc:  # a broken validator is the component's fault: say whose
            self.fail(path, f"environment {name!r} could not be checked: {type(exc).__name__}: {exc}")
            return None
        for sub, message in issues:
            self.fail(path + tuple(sub), message, key=bool(sub) and sub[0] == "adversary")
        return None if issues else decl

    # --- curricula ---------------------------------------------------------------------------------
    def curriculum(self, ref: Any, path: Loc) -> tuple[str, str, dict[str, Any], dict[str, Loc], Any] | None:
        """(name, label, params, where each parameter the suite set is, component) of one reference."""
        if isinstance(ref, str):
            if ref in self.suite_curricula:
                label = ref
                ref_entry, path = self.suite_curricula[ref], ("curricula", ref)
            else:
                label, ref_entry = ref, {"name": ref}
        else:
            ref_entry = ref
            label = None
        entry = _validate(self.doc, CurriculumEntry, ref_entry, path, self.problems)
        if entry is None:
            return None
        component = self.registry.find("curriculum", entry.name)
        if component is None:
            known = self.registry.names("curriculum") + list(self.suite_curricula)
            where = path if isinstance(ref_entry, str) or "name" not in ref_entry else path + ("name",)
            self.fail(where, f"unknown curriculum {entry.name!r}{did_you_mean(entry.name, known)}; "
                             f"known: {', '.join(sorted(known))}")
            return None
        raw_params = ref_entry.get("params", {}) if isinstance(ref_entry, dict) else {}
        inline = isinstance(ref_entry, dict) and "params" not in ref_entry
        params = self.params(component.params, entry.params, path if inline else path + ("params",))
        if params is None:
            return None
        del raw_params
        given = {}
        for key in entry.params:
            inline_at = path + (key,)
            given[key] = inline_at if inline_at in self.doc.positions else path + ("params", key)
        return entry.name, entry.label or label or entry.name, params, given, component

    def params(self, model: type[BaseModel], data: dict, path: Loc) -> dict[str, Any] | None:
        validated = _validate(self.doc, model, data, path, self.problems)
        return None if validated is None else validated.model_dump(mode="json")

    # --- algorithms --------------------------------------------------------------------------------
    def algorithm(self, index: int, raw: Any) -> list[dict[str, Any]]:
        path: Loc = ("algorithms", index)
        data = {"name": raw} if isinstance(raw, str) else raw
        if not isinstance(data, dict):
            self.fail(path, "an algorithm is a name or a mapping (name:, params:, curriculum:)")
            return []
        entry = _validate(self.doc, AlgorithmEntry, data, path, self.problems)
        if entry is None:
            return []
        component = self.registry.find("algorithm", entry.name)
        if component is None:
            known = self.registry.names("algorithm")
            where = path if isinstance(raw, str) else path + ("name",)
            self.fail(where, f"unknown algorithm {entry.name!r}{did_you_mean(entry.name, known)}; "
                             f"known: {', '.join(known)}")
            return []
        params = self.params(component.params, entry.params, path + ("params",))
        caps = component.capabilities
        refs = entry.curriculum
        if refs is not None and not caps.uses_curriculum:
            self.fail(path + ("curriculum",), f"algorithm {entry.name!r} takes no curriculum")
            return []
        if refs is None and caps.uses_curriculum and caps.default_curriculum:
            refs = caps.default_curriculum
        if refs is None and caps.curriculum_required:
            self.fail(path, f"algorithm {entry.name!r} needs a curriculum (curriculum: NAME)")
            return []
        variants: list[tuple[str | None, str, dict[str, Any], dict[str, Loc], Any]] = []
        ref_list = refs if isinstance(refs, list) else ([refs] if refs is not None else [])
        for j, ref in enumerate(ref_list):
            sub = path + ("curriculum", j) if isinstance(refs, list) else path + ("curriculum",)
            resolved = self.curriculum(ref.model_dump() if isinstance(ref, CurriculumEntry)
                                       else ref, sub)
            if resolved is not None:
                variants.append(resolved)
        if not ref_list:
            variants.append((None, "", {}, {}, None))
        if params is None or len(variants) != max(1, len(ref_list)):
            return []
        out = []
        for cname, clabel, cparams, cgiven, ccomponent in variants:
            base = entry.label or entry.name
            single = not isinstance(refs, list)
            plain = cname is None or single and (entry.label or cname == caps.default_curriculum)
            label = base if plain else f"{base}[{clabel}]"
            out.append({"name": entry.name, "label": label, "params": params, "curriculum": cname,
                        "curriculum_label": clabel, "curriculum_params": cparams, "path": path,
                        "component": component, "environments": entry.environments,
                        "curriculum_given": cgiven, "curriculum_component": ccomponent})
        return out

    # --- whole suite -------------------------------------------------------------------------------
    def resolve(self) -> Plan:
        doc = self.doc
        raw = doc.data
        if self.profile != DEFAULT_PROFILE:
            profiles = raw.get("profiles") or {}
            if not isinstance(profiles, dict) or self.profile not in profiles:
                known = sorted(profiles) if isinstance(profiles, dict) else []
                path: Loc = ("profiles",) if "profiles" in raw else ()
                raise SuiteError([doc.problem(path, f"unknown profile {self.profile!r}"
                                                    f"{did_you_mean(self.profile, known)}; known: "
                                                    f"{', '.join(known) or 'none'}", key=True)])
        doc = apply_overrides(apply_profile(doc, self.profile), self.overrides)
        self.doc = doc
        data = doc.data
        suite = _validate(doc, Suite, data, (), self.problems)
        if isinstance(data.get("profiles"), dict):
            for name, body in data["profiles"].items():
                if isinstance(body, dict):
                    unknown = [k for k in body if k not in Suite.model_fields or k == "profiles"]
                    for k in unknown:
                        self.fail(("profiles", name, k), f"unknown key {k!r} in profile {name!r}"
                                  f"{did_you_mean(k, Suite.model_fields)}", key=True)
        if suite is None:
            self._lenient(data)
            raise SuiteError(self.problems)
        self.suite_curricula = {k: v.model_dump() for k, v in suite.curricula.items()}
        envs = [self.environment(i, e) for i, e in enumerate(suite.environments)]
        ids = [e.id for e in envs if e is not None]
        for dup in sorted({i for i in ids if ids.count(i) > 1}):
            self.fail(("environments",), f"two environments share the id {dup!r}: give one an id:")
        algos = [a for i, e in enumerate(suite.algorithms) for a in self.algorithm(i, e)]
        for algo in algos:
            for j, name in enumerate(algo["environments"] or []):
                if name not in ids:
                    self.fail(algo["path"] + ("environments", j),
                              f"no environment has the id {name!r}{did_you_mean(name, ids)}")
        owner: dict[tuple[str, str], Loc] = {}
        evaluation = self.block("evaluation", "qarl_bench.run.evaluation", "EvaluationConfig", suite)
        report = self.block("report", "qarl_bench.report", "ReportConfig", suite)
        trials: list[Trial] = []
        seeds = suite.seed_list()
        budget = suite.budget.model_dump()
        for env in envs:
            for algo in algos:
                if env is None:
                    continue
                if algo["environments"] is not None and env.id not in algo["environments"]:
                    continue
                if (env.id, algo["label"]) in owner:
                    self.fail(algo["path"], f"two algorithm entries give environment {env.id!r} the "
                                            f"label {algo['label']!r}: give one a label:")
                    continue
                owner[(env.id, algo["label"])] = algo["path"]
                if algo["component"].capabilities.needs_adversary and env.adversary is None:
                    self.fail(algo["path"], f"algorithm {algo['name']!r} needs an adversary, but "
                                            f"environment {env.id!r} declares none (adversary:)")
                    continue
                cparams = self.task_curriculum(env, algo, budget)
                if cparams is None:
                    continue
                for seed in seeds:
                    if not self.selected(suite, env.id, algo["label"], seed):
                        continue
                    trials.append(Trial(
                        suite=suite.name, profile=self.profile, environment=env,
                        algorithm=algo["name"], algorithm_label=algo["label"],
                        params=algo["params"], curriculum=algo["curriculum"],
                        curriculum_label=algo["curriculum_label"],
                        curriculum_params=cparams, seed=seed, budget=budget,
                        precision=suite.precision, device=suite.device,
                        seed_batch=suite.seed_batch, evaluation=evaluation or {},
                        report=report or {},
                        estimate=estimate(algo["component"], algo["params"], budget, env,
                                          self.eval_steps(env, evaluation, budget, algo)),
                    ))
        if self.problems:
            raise SuiteError(self.problems)
        if not trials:
            raise SuiteError([doc.problem((), "the suite selects no trial (check include/exclude)")])
        resolved = suite.model_dump(mode="json", exclude={"profiles"})
        warnings = tuple(sorted(set(self.warnings), key=lambda p: (p.file, p.line, p.col, p.message)))
        return Plan(suite=suite.name, profile=self.profile, file=doc.file,
                    file_hash=_file_hash(doc.file), resolved=resolved, trials=tuple(trials),
                    overrides=self.overrides, warnings=warnings)

    def task_curriculum(self, env: EnvironmentDecl, algo: dict, budget: dict) -> dict[str, Any] | None:
        """The curriculum parameters of one (environment, algorithm): the environment's per-task
        settings (``curriculum: {xi: ...}``) fill every parameter the curriculum's own entry left
        unset. Warns when the threshold xi is out of the environment's reach."""
        cparams, component = algo["curriculum_params"], algo["curriculum_component"]
        if component is None:
            return cparams
        given: dict[str, Loc] = dict(algo["curriculum_given"])
        settings, at = self.env_curricula.get(env.id, (None, ()))
        if settings is not None:
            fields = component.params.model_fields
            overrides = {k: v for k, v in settings.model_dump(exclude_none=True).items()
                         if k in fields and k not in given}
            if overrides:
                cparams = self.params(component.params, {**cparams, **overrides}, at)
                if cparams is None:
                    return None
                given.update({k: at + (k,) for k in overrides})
        xi = cparams.get("xi")
        bound = self.return_bound(env, budget)
        if isinstance(xi, int | float) and bound is not None and xi > bound:
            where = given.get("xi", algo["path"])
            horizon = env.horizon or budget["horizon"]
            self.warn(where, f"xi = {xi:g} of curriculum {algo['curriculum']!r} on {env.id!r} exceeds "
                             f"the largest discounted return the environment can pay, {bound:.4g} "
                             f"({self.max_rewards[env.id]:g} per step over {horizon} steps at gamma "
                             f"{env.gamma:g}): the teacher will never move")
        return cparams

    def return_bound(self, env: EnvironmentDecl, budget: dict) -> float | None:
        """sum_{t < H} gamma^t * (largest reward per step), or None where the reward bound is unknown."""
        reward = self.max_rewards.get(env.id)
        if reward is None:
            return None
        horizon, gamma = env.horizon or budget["horizon"], env.gamma
        steps = horizon if gamma == 1 else (1 - gamma ** horizon) / (1 - gamma)
        return reward * steps

    def eval_steps(self, env: EnvironmentDecl, evaluation: dict | None, budget: dict,
                   algo: dict) -> int:
        """Evaluation env steps of one trial; an impossible grid is a located problem, once."""
        from qarl_bench.run import evaluation as ev

        try:
            cfg = ev.EvaluationConfig.model_validate(evaluation or {})
            ev.grid_parameters(env, cfg)
        except Exception as exc:  # noqa: BLE001 - reported at the evaluation block
            key = ("evaluation", "grid") if "grid" in (evaluation or {}) else ("evaluation",)
            message = f"environment {env.id!r}: {exc}"
            if all(p.message != message for p in self.problems):
                self.fail(key, message)
            return 0
        horizon = env.horizon or budget["horizon"]
        return ev.env_steps(env, cfg, horizon, algo["component"].capabilities.needs_adversary)

    def _lenient(self, data: dict) -> None:
        """After a broken top level, still check the entries, so every problem shows at once."""
        curricula = data.get("curricula")
        self.suite_curricula = curricula if isinstance(curricula, dict) else {}
        for key, check in (("environments", self.environment), ("algorithms", self.algorithm)):
            items = data.get(key)
            if isinstance(items, list):
                for i, item in enumerate(items):
                    try:
                        check(i, item)
                    except Exception:  # noqa: S112 - the top-level problems are reported anyway
                        continue

    def block(self, key: str, module: str, model: str, suite: Suite) -> dict[str, Any] | None:
        import importlib

        try:
            cls = getattr(importlib.import_module(module), model)
        except (ImportError, AttributeError):
            return dict(getattr(suite, key))
        return self.params(cls, getattr(suite, key), (key,))

    @staticmethod
    def selected(suite: Suite, env: str, algo: str, seed: int) -> bool:
        def match(f, value):
            return f is None or value == f or (isinstance(f, list) and value in f)

        def hit(flt) -> bool:
            return (match(flt.environment, env) and match(flt.algorithm, algo)
                    and match(flt.seed, seed))

        if suite.include and not any(hit(f) for f in suite.include):
            return False
        return not any(hit(f) for f in suite.exclude)


def estimate(component: Any, params: dict, budget: dict, env: EnvironmentDecl,
             eval_env_steps: int = 0) -> dict[str, int]:
    """Training env steps and gradient updates of one trial. A SAC-family learner (params with
    ``learning_starts`` and ``update_every``) updates only once its buffer holds ``learning_starts``
    transitions, then every ``update_every``-th stored one; each phase's player learns from its own."""
    caps = component.capabilities
    horizon = env.horizon or budget["horizon"]
    phases = caps.phases_per_iteration
    steps = budget["iterations"] * phases * budget["episodes_per_phase"] * horizon
    try:
        p = component.params.model_validate(params)
    except Exception:  # the params are reported by validation; the estimate stays rough
        p = None
    starts, every = getattr(p, "learning_starts", None), getattr(p, "update_every", None)
    if isinstance(starts, int) and isinstance(every, int):
        per_player = steps // phases
        due = max(0, per_player // every - (starts - 1) // every)
        updates = phases * due * int(getattr(p, "gradient_steps", 1))
    else:
        rate = caps.updates_per_env_step
        if component.update_rate is not None and p is not None:
            rate = component.update_rate(p)
        updates = int(steps * rate)
    return {"env_steps": int(steps), "updates": int(updates), "eval_env_steps": eval_env_steps}


def _file_hash(file: str) -> str:
    try:
        return hashlib.sha256(Path(file).read_bytes()).hexdigest()
    except OSError:
        return ""


def resolve_file(path: str | Path, profile: str | None = None,
                 registry: Registry | None = None, overrides: Sequence[str] = ()) -> Plan:
    """Load, validate and expand one suite file. Raises SuiteError listing every problem.
    ``overrides``: ``KEY=VALUE`` texts applied after the profile (see ``qarl_bench.suite.overrides``)."""
    doc = load_file(path)
    return Resolver(doc, profile, registry or default_registry(), overrides).resolve()
