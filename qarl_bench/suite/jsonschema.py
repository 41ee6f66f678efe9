"""The JSON Schema of suite files, for editors (``qarl-bench schema`` -> docs/suite.schema.json).

Generated from the same pydantic models ``resolve`` validates with, and from every registered plugin's
params, so an editor completes ``params:`` of each algorithm and curriculum by its ``name``. The schema
is the shape of the file only: what depends on the registry's components at run time (body names, a
suite's own curriculum labels, the profiles' references to base entries) is checked by ``validate``.
Point an editor at it, e.g. with the YAML language server: ``# yaml-language-server: $schema=...``.
"""

from __future__ import annotations

import copy
import json
import sys
from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from qarl_bench.api import ActionAdversaryDecl, AdversaryDecl, ObservationAdversaryDecl, PerturbationDecl
from qarl_bench.registry import Registry, build_registry
from qarl_bench.suite.schema import BudgetConfig, EnvironmentEntry, Suite

SCHEMA_ID = "https://qarl-bench.invalid/suite.schema.json"


def _ref(name: str) -> dict[str, str]:
    return {"$ref": f"#/$defs/{name}"}


def build(registry: Registry) -> dict[str, Any]:
    from qarl_bench.suite.schema import EvaluationConfig, ReportConfig

    algorithms = {n: registry.get("algorithm", n) for n in registry.names("algorithm")}
    curricula = {n: registry.get("curriculum", n) for n in registry.names("curriculum")}
    models: list[type[BaseModel]] = [Suite, BudgetConfig, EnvironmentEntry, AdversaryDecl,
                                     ActionAdversaryDecl, ObservationAdversaryDecl,
                                     PerturbationDecl, EvaluationConfig, ReportConfig]
    for component in [*algorithms.values(), *curricula.values()]:
        if component.params not in models:
            models.append(component.params)
    keys, top = models_json_schema([(m, "validation") for m in models],
                                   ref_template="#/$defs/{model}")
    defs: dict[str, Any] = top["$defs"]

    def name_of(model: type[BaseModel]) -> str:
        return keys[(model, "validation")]["$ref"].rsplit("/", 1)[-1]

    # robustness: a whole declaration, a partial override of a preset's (e.g. {points: 5}), or null
    override = copy.deepcopy(defs[name_of(PerturbationDecl)])
    override.pop("required", None)
    override["title"] = "PerturbationOverride"
    override["description"] = "keys that replace those of the preset's parameter of this name"
    defs["PerturbationOverride"] = override
    environment = copy.deepcopy(defs[name_of(EnvironmentEntry)])
    environment["properties"]["adversary"] = {
        "anyOf": [_ref(name_of(AdversaryDecl)), _ref(name_of(ActionAdversaryDecl)),
                  _ref(name_of(ObservationAdversaryDecl)),
                  {"type": "object", "required": ["kind"], "description": "a plugin's adversary kind"},
                  {"const": False}, {"type": "null"}],
        "description": environment["properties"]["adversary"].get("description", ""),
    }
    environment["properties"]["robustness"] = {
        "anyOf": [{"type": "object", "additionalProperties": {
            "anyOf": [_ref(name_of(PerturbationDecl)), _ref("PerturbationOverride"), {"type": "null"}]}},
            {"type": "null"}],
        "description": "name -> a perturbation declaration, a partial override of the preset's, or "
                       "null to drop the preset's parameter of that name",
    }
    defs["EnvironmentEntry"] = environment
    defs["Environment"] = {"anyOf": [{"enum": registry.names("environment")}, _ref("EnvironmentEntry")],
                           "description": "a registered preset's name, or an entry"}

    per_curriculum = []
    for name, component in curricula.items():
        params = name_of(component.params)
        inline = copy.deepcopy(defs[params].get("properties", {}))
        defs[f"curriculum:{name}"] = {
            "type": "object", "description": component.description,
            "properties": {"name": {"const": name}, "label": {"type": "string"},
                           "params": _ref(params), **inline},
            "required": ["name"], "additionalProperties": False,
        }
        per_curriculum.append(_ref(f"curriculum:{name}"))
    defs["CurriculumRef"] = {"anyOf": [{"type": "string", "description": "a curriculum's name or a "
                                        "label of the suite's curricula:"}, *per_curriculum]}

    per_algorithm = []
    for name, component in algorithms.items():
        defs[f"algorithm:{name}"] = {
            "type": "object", "description": component.description,
            "properties": {
                "name": {"const": name}, "label": {"type": "string"},
                "params": _ref(name_of(component.params)),
                "curriculum": {"anyOf": [_ref("CurriculumRef"),
                                         {"type": "array", "items": _ref("CurriculumRef")},
                                         {"type": "null"}]},
                "environments": {"anyOf": [{"type": "array", "items": {"type": "string"}},
                                           {"type": "null"}]},
            },
            "required": ["name"], "additionalProperties": False,
        }
        per_algorithm.append(_ref(f"algorithm:{name}"))
    defs["Algorithm"] = {"anyOf": [{"enum": list(algorithms)}, *per_algorithm],
                         "description": "a registered algorithm's name, or an entry"}

    suite = copy.deepcopy(defs[name_of(Suite)])
    props = suite["properties"]
    props["environments"] = {**props["environments"], "items": _ref("Environment")}
    props["algorithms"] = {**props["algorithms"], "items": _ref("Algorithm")}
    props["curricula"] = {"type": "object", "additionalProperties": {"anyOf": per_curriculum},
                          "description": props["curricula"].get("description", "")}
    props["evaluation"] = {**_ref(name_of(EvaluationConfig))}
    props["report"] = {**_ref(name_of(ReportConfig))}
    profile = {"type": "object", "additionalProperties": False,
               "properties": {k: copy.deepcopy(v) for k, v in props.items() if k != "profiles"}}
    for key in ("environments", "algorithms"):  # a plain string may name an entry of the base list
        profile["properties"][key]["items"] = {"anyOf": [{"type": "string"},
                                                         profile["properties"][key]["items"]]}
    props["profiles"] = {"type": "object", "additionalProperties": profile,
                         "description": props["profiles"].get("description", "")}
    del defs[name_of(Suite)]
    suite.update(title="qarl-bench suite", description="A suite file of qarl-bench (generated by "
                 "`qarl-bench schema`; do not edit by hand).")
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID, **suite,
            "$defs": defs}


def render(registry: Registry) -> str:
    return json.dumps(build(registry), indent=2) + "\n"


def main() -> None:
    sys.stdout.write(render(build_registry()))


if __name__ == "__main__":
    main()
