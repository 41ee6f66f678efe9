"""Generate docs/suite-reference.md from the models (``python -m qarl_bench.suite.reference``).

Defaults and descriptions live once, in the pydantic models; this page is only their rendering, and a
test fails when the committed page differs from what the models say.
"""

from __future__ import annotations

import re
import sys
import typing
from typing import Any

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from qarl_bench.api import ActionAdversaryDecl, AdversaryDecl, ObservationAdversaryDecl, PerturbationDecl
from qarl_bench.registry import Registry, build_registry
from qarl_bench.suite.schema import (
    AlgorithmEntry,
    BestResponseConfig,
    BudgetConfig,
    CurriculumEntry,
    EnvironmentCurriculum,
    EnvironmentEntry,
    EvaluationConfig,
    ReportConfig,
    Suite,
)


def _bounds(metadata: list[Any]) -> str:
    """' 1..1000', ' >= 0', ' > 0' and ' (at most N)' from annotated-types constraints."""
    found: dict[str, Any] = {}
    for item in metadata:
        for inner in getattr(item, "metadata", None) or [item]:  # a Field(...) holds its own list
            for attr in ("gt", "ge", "lt", "le", "max_length"):
                if getattr(inner, attr, None) is not None:
                    found[attr] = getattr(inner, attr)
    low = f" >= {found['ge']}" if "ge" in found else f" > {found['gt']}" if "gt" in found else ""
    if "ge" in found and "le" in found:
        text = f" {found['ge']}..{found['le']}"
    elif "le" in found or "lt" in found:
        text = low + (f" <= {found['le']}" if "le" in found else f" < {found['lt']}")
    else:
        text = low
    return text + (f" (at most {found['max_length']})" if "max_length" in found else "")


def _structure(annotation: Any) -> str:
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return _structure(args[0]) + _bounds(list(annotation.__metadata__))
    if origin is typing.Literal:
        return "Literal[" + ", ".join(repr(a) for a in args) + "]"
    if origin is typing.Union:
        return "Union[" + ", ".join(_structure(a) for a in args) + "]"
    if origin is not None:
        return f"{getattr(origin, '__name__', origin)}[{', '.join(_structure(a) for a in args)}]"
    return _type(annotation)


def _type(annotation: Any) -> str:
    if "FieldInfo" in str(annotation):  # constrained members of a union: render them structurally
        return _structure(annotation).replace("|", "\\|")
    text = getattr(annotation, "__name__", None) if isinstance(annotation, type) else None
    text = text or str(annotation)
    for noise in ("typing.", "qarl_bench.api.", "qarl_bench.suite.schema.", "qarl_bench.run.evaluation.",
                  "annotated_types.", "pydantic.types."):
        text = text.replace(noise, "")
    text = re.sub(r"Annotated\[(\w+), Gt\(gt=([\d.]+)\)\]", r"\1 > \2", text)
    text = re.sub(r"Annotated\[(\w+), Ge\(ge=([\d.]+)\)\]", r"\1 >= \2", text)
    text = text.replace("NoneType", "None")
    return text.replace("|", "\\|")


def _default(field: Any) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
    elif field.default is PydanticUndefined:
        return "required"
    else:
        value = field.default
    if isinstance(value, BaseModel):
        return "see below"
    return f"`{value!r}`" if value not in ({}, []) else "empty"


def model_table(model: type[BaseModel]) -> list[str]:
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for name, field in model.model_fields.items():
        meaning = (field.description or "").replace("|", "\\|").replace("\n", " ")
        lines.append(f"| `{name}` | {_type(field.annotation)} | {_default(field)} | {meaning} |")
    return lines


def render(registry: Registry) -> str:
    out = ["# Suite reference", "",
           "Generated from the models by `python -m qarl_bench.suite.reference`; do not edit by hand.", ""]
    sections: list[tuple[str, type[BaseModel]]] = [
        ("Top level", Suite), ("budget", BudgetConfig), ("environments: entry", EnvironmentEntry),
        ("environments: entry: curriculum", EnvironmentCurriculum),
        ("adversary", AdversaryDecl), ("adversary (kind: action)", ActionAdversaryDecl),
        ("adversary (kind: observation)", ObservationAdversaryDecl),
        ("robustness: entry", PerturbationDecl),
        ("algorithms: entry", AlgorithmEntry), ("curriculum", CurriculumEntry),
        ("evaluation", EvaluationConfig), ("evaluation.best_response", BestResponseConfig),
        ("report", ReportConfig),
    ]
    for title, model in sections:
        out += [f"## {title}", ""]
        if model.__doc__:
            out += [" ".join(model.__doc__.split()), ""]
        out += model_table(model) + [""]
    for kind, title in (("algorithm", "Algorithms"), ("curriculum", "Curricula")):
        out += [f"## {title} (`params:`)", ""]
        for name in registry.names(kind):
            component = registry.get(kind, name)
            out += [f"### `{name}`", "", component.description, ""]
            if component.params.model_fields:
                out += model_table(component.params) + [""]
            else:
                out += ["No parameters.", ""]
    out += environments(registry)
    return "\n".join(out)


def _adversary(decl: Any) -> str:
    if not decl:
        return "none"
    bodies = decl.get("bodies", {})
    axes = {tuple(v) for v in bodies.values()}
    bound = decl.get("bound", 1.0)
    if len(axes) == 1:
        return f"{', '.join(bodies)} ({', '.join(next(iter(axes)))}); bound {bound:g}"
    return "; ".join(f"{b} ({', '.join(a)})" for b, a in bodies.items()) + f"; bound {bound:g}"


def _perturbation(name: str, d: dict[str, Any]) -> str:
    where = d.get("body") or ", ".join(d.get("bodies") or ()) or d.get("field") or "all geoms"
    if d["kind"] == "friction":
        where = ", ".join(d.get("geoms") or ()) or "all geoms"
    mode = "x nominal" if d.get("mode") == "scale" else ""
    low, high = d["range"]
    unit = f" {mode}" if mode else ""
    return f"`{name}`: {d['kind']} of {where}, [{low:g}, {high:g}]{unit}, {d.get('points', 11)} points"


def environments(registry: Registry) -> list[str]:
    """Every environment component; for presets, the adversary and the robustness parameters."""
    out = ["## Environments", "",
           "A preset's declaration is overridden key by key by the suite's entry: `adversary: false` "
           "removes its adversary; under `robustness:`, a mapping of some keys changes those keys of "
           "the preset's parameter of that name (e.g. `{pole_mass: {points: 5}}`), a mapping with "
           "`kind:` replaces it, and `null` drops it (e.g. `robustness: {friction: null}`: no friction "
           "sweep; `evaluation.grid: true` takes the first two parameters left, in the order listed "
           "here, and there is no grid when fewer than two are left).", "",
           "| name | description | adversary | robustness parameters (evaluated range, points) |",
           "|---|---|---|---|"]
    for name in registry.names("environment"):
        component = registry.get("environment", name)
        defaults = dict(component.defaults)
        if "task" not in defaults:  # a backend: the suite declares everything
            out.append(f"| `{name}` | {component.description} | declared | declared |")
            continue
        robustness = defaults.get("robustness") or {}
        params = "; ".join(_perturbation(n, d) for n, d in robustness.items()) or "none"
        out.append(f"| `{name}` | {component.description} | {_adversary(defaults.get('adversary'))} "
                   f"| {params} |")
    out.append("")
    return out


def main() -> None:
    sys.stdout.write(render(build_registry()))


if __name__ == "__main__":
    main()
