"""Trials: frozen, content-addressed units of work, and the plan's estimate of what they cost."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from functools import cached_property
from typing import Any

from pydantic import ValidationError

from qarl_bench.api import Budget, EnvironmentDecl
from qarl_bench.errors import Problem, UserError
from qarl_bench.suite.schema import EvaluationConfig, ReportConfig

TRIAL_FORMAT = 1  # bump when the meaning of a stored trial changes


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: the same bytes in every process and on every machine."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, default=str)


def digest(obj: Any, n: int = 12) -> str:
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()[:n]


def effective_horizon(environment: EnvironmentDecl, budget: Budget) -> int:
    """The control steps per episode a trial plays: the environment's own horizon, else the budget's."""
    return environment.horizon or budget.horizon


@dataclass(frozen=True)
class Trial:
    """One seed of one (environment, algorithm, curriculum variant): what is trained and evaluated.

    ``budget`` is the suite's ``budget:`` block without its timeout (its ``horizon`` is the budget's;
    the horizon the trial plays is ``horizon``); ``evaluation`` is the validated ``evaluation:`` block
    with ``threats`` resolved for this environment; ``report`` the validated ``report:`` block.
    """

    suite: str
    profile: str
    environment: EnvironmentDecl
    algorithm: str
    algorithm_label: str
    params: dict[str, Any]
    curriculum: str | None
    curriculum_label: str
    curriculum_params: dict[str, Any]
    seed: int
    budget: Budget
    precision: str
    device: str
    seed_batch: int | str
    evaluation: EvaluationConfig
    report: ReportConfig = field(default_factory=ReportConfig)
    timeout: float | None = field(default=None, compare=False)  # seconds per group attempt; not in the id
    estimate: dict[str, int] = field(default_factory=dict, compare=False)

    def training_config(self, with_seed: bool = True) -> dict[str, Any]:
        """What determines the trained result. Execution details (device, batching) are not in it."""
        config = {
            "format": TRIAL_FORMAT,
            "environment": self.environment.model_dump(mode="json"),
            "algorithm": self.algorithm,
            "params": self.params,
            "curriculum": self.curriculum,
            "curriculum_params": self.curriculum_params,
            "budget": asdict(self.budget),
            "precision": self.precision,
        }
        if with_seed:
            config["seed"] = self.seed
        return config

    @cached_property
    def id(self) -> str:
        return digest(self.training_config())

    @cached_property
    def group_key(self) -> str:
        """Trials that differ only by seed share it: they can be trained together."""
        return digest(self.training_config(with_seed=False))

    @cached_property
    def evaluation_id(self) -> str:
        return digest(self.evaluation_json())

    @property
    def env_id(self) -> str:
        return self.environment.id

    @property
    def horizon(self) -> int:
        """The control steps per episode this trial plays (training, curves and evaluation)."""
        return effective_horizon(self.environment, self.budget)

    def evaluation_json(self) -> dict[str, Any]:
        """The evaluation settings as stored (``trials.config``) and hashed into ``evaluation_id``."""
        return self.evaluation.model_dump(mode="json")

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "suite": self.suite,
            "profile": self.profile,
            **self.training_config(),
            "algorithm_label": self.algorithm_label,
            "curriculum_label": self.curriculum_label,
            "device": self.device,
            "seed_batch": self.seed_batch,
            "evaluation": self.evaluation_json(),
            "evaluation_id": self.evaluation_id,
            "report": self.report.model_dump(mode="json"),
        }

    @classmethod
    def from_json(cls, config: dict[str, Any]) -> Trial:
        """The Trial a stored configuration (``to_json``, the store's ``trials.config``) describes; its
        id must come out the same, or this version would train something else under that id."""
        try:
            trial = cls(
                suite=config["suite"], profile=config["profile"],
                environment=EnvironmentDecl.model_validate(config["environment"]),
                algorithm=config["algorithm"], algorithm_label=config["algorithm_label"],
                params=config["params"], curriculum=config["curriculum"],
                curriculum_label=config["curriculum_label"],
                curriculum_params=config["curriculum_params"],
                seed=config["seed"], budget=Budget(**config["budget"]), precision=config["precision"],
                device=config["device"], seed_batch=config.get("seed_batch", "auto"),
                evaluation=EvaluationConfig.model_validate(config["evaluation"]),
                report=ReportConfig.model_validate(config.get("report", {})),
            )
        except (KeyError, TypeError, ValidationError) as exc:
            if isinstance(exc, ValidationError):
                first = exc.errors()[0]
                where = ".".join(map(str, first["loc"]))
                what = f"does not read ({exc.title}: {where}: {first['msg']})"
            else:
                what = f"lacks {exc}" if isinstance(exc, KeyError) else f"does not read ({exc})"
            raise UserError(f"trial {config.get('id', '?')}: its stored configuration {what}; use "
                            "the version that ran it") from None
        if trial.id != config["id"]:
            raise UserError(f"trial {config['id']}: its stored configuration no longer gives its id "
                            f"(this version computes {trial.id}); use the version that ran it")
        return trial


@dataclass(frozen=True)
class Plan:
    suite: str
    profile: str
    file: str
    file_hash: str
    resolved: dict[str, Any]
    trials: tuple[Trial, ...]
    overrides: tuple[str, ...] = ()  # the command line's --set KEY=VALUE, in order
    warnings: tuple[Problem, ...] = ()  # located, like errors, but the suite still runs

    def totals(self) -> dict[str, int]:
        keys = ("env_steps", "updates", "eval_env_steps")
        return {k: sum(t.estimate.get(k, 0) for t in self.trials) for k in keys}


def group_trials(trials: list[Trial], batch: int) -> list[list[Trial]]:
    """Trials of the same group key in chunks of at most ``batch`` seeds, in a stable order."""
    by_key: dict[str, list[Trial]] = {}
    for t in trials:
        by_key.setdefault(t.group_key, []).append(t)
    groups = []
    for members in by_key.values():
        members = sorted(members, key=lambda t: t.seed)
        groups += [members[i : i + batch] for i in range(0, len(members), batch)]
    return groups
