"""docs/paper-protocol.md stays true: every option it names exists with the stated default, the
default profile of suites/mujoco.yaml resolves to the default column and ``--profile paper`` to the
authors' column."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from qarl_bench.api import PerturbationDecl
from qarl_bench.registry import build_registry
from qarl_bench.report import ReportConfig
from qarl_bench.suite.resolve import resolve_file
from qarl_bench.suite.schema import EvaluationConfig

ROOT = Path(__file__).resolve().parents[2]
TABLE = ROOT / "docs" / "paper-protocol.md"
SUITE = ROOT / "suites" / "mujoco.yaml"
ABSENT = object()
BLOCKS = {"evaluation": EvaluationConfig, "report": ReportConfig}


def rows() -> list[dict[str, str]]:
    lines = [ln for ln in TABLE.read_text().splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    out = []
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert len(cells) == len(header), line
        out.append(dict(zip(header, cells, strict=True)))
    return out


def code(cell: str) -> str | None:
    match = re.fullmatch(r"`([^`]*)`", cell)
    return match.group(1) if match else None


def value(cell: str) -> Any:
    text = code(cell)
    assert text is not None, f"a value cell is one `code` span, not {cell!r}"
    return ABSENT if text == "absent" else yaml.safe_load(text)


def plain(x: Any) -> Any:
    """Tuples as lists, models as dicts: what the table's YAML values compare to."""
    return x if x is ABSENT else json.loads(json.dumps(x, default=list))


OPTIONS = [r for r in rows() if code(r["option"]) is not None]


@pytest.fixture(scope="module")
def plans():
    return {profile: resolve_file(SUITE, profile) for profile in (None, "paper")}


def parse(option: str) -> tuple[list[str], list[str] | None]:
    path, _, envs = option.partition("@")
    return path.strip().split("."), [e.strip() for e in envs.split(",")] if envs else None


def schema_default(parts: list[str]) -> Any:
    """The declared default of the option (ABSENT for a robustness parameter's own fields)."""
    head, field = parts[0], parts[-1]
    if head in BLOCKS:
        model = BLOCKS[head]
    elif head == "robustness":
        model = PerturbationDecl
    else:
        registry = build_registry()
        component = registry.find("algorithm", head) or registry.find("curriculum", head)
        assert component is not None, f"no algorithm or curriculum {head!r}"
        model = component.params
    assert field in model.model_fields, f"{model.__name__} has no field {field!r}"
    info = model.model_fields[field]
    assert info.description, f"{model.__name__}.{field} has no description"
    return info.default


def resolved(plan, parts: list[str], envs: list[str] | None) -> list[Any]:
    """Every value the option takes among the plan's trials (in scope)."""
    head, field = parts[0], parts[-1]
    out = []
    for trial in plan.trials:
        if envs is not None and trial.env_id not in envs:
            continue
        if head in BLOCKS:
            out.append(getattr(BLOCKS[head].model_validate(getattr(trial, head)), field))
        elif head == "robustness":
            name = parts[1]
            decls = trial.environment.robustness
            if name == "mass":
                out += [getattr(d, field) for d in decls.values() if d.kind == "mass"]
            else:
                out.append(getattr(decls[name], field) if name in decls else ABSENT)
        elif trial.algorithm == head:
            params = build_registry().get("algorithm", head).params.model_validate(trial.params)
            out.append(getattr(params, field))
        elif trial.curriculum == head:
            params = build_registry().get("curriculum", head).params.model_validate(
                trial.curriculum_params)
            out.append(getattr(params, field))
    return out


def test_the_table_names_options_for_every_point():
    numbers = {re.match(r"\d+", r["#"]).group() for r in rows()}
    assert {str(i) for i in range(1, 11)} <= numbers
    assert len(OPTIONS) >= 10


@pytest.mark.parametrize("row", OPTIONS, ids=lambda r: f"{r['#']}:{code(r['option'])}")
def test_option_exists_with_its_default_and_the_profiles_resolve_to_the_table(row, plans):
    parts, envs = parse(code(row["option"]))
    default, paper = value(row["default"]), value(row["paper"])
    declared = schema_default(parts)
    if not (parts[0] == "robustness" and parts[1] != "mass"):
        assert plain(declared) == plain(default), f"declared default {declared!r}"
    assert plain(default) != plain(paper), "an option whose paper value is its default"
    for profile, expected in ((None, default), ("paper", paper)):
        got = resolved(plans[profile], parts, envs)
        assert got, f"no trial of profile {profile!r} in the scope of {row['option']}"
        wrong = sorted({repr(plain(g)) for g in got if plain(g) != plain(expected)})
        assert not wrong, f"profile {profile or 'default'}: {row['option']} is {wrong}, " \
                          f"the table says {expected!r}"


def test_every_profile_gives_the_papers_threshold_per_task(plans):
    """xi is 1 on hopper and 10 elsewhere, for QARL's and Force-Curriculum's teachers alike, in the
    base suite and in the paper profile (whose environment list restates every task)."""
    for profile, plan in plans.items():
        xis = {(t.environment.id, t.algorithm): t.curriculum_params["xi"] for t in plan.trials
               if t.algorithm in ("qarl", "force-curriculum")}
        assert len(xis) == 32, profile
        wrong = {k: v for k, v in xis.items() if v != (1 if k[0] == "hopper-hop" else 10)}
        assert not wrong, (profile, wrong)
