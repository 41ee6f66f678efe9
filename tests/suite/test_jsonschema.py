"""docs/suite.schema.json is what the models and the registered plugins say, and the repository's
suites are valid under it while a misspelled param is not."""

import json
from pathlib import Path

import pytest
import yaml

from qarl_bench.cli import main
from qarl_bench.registry import build_registry
from qarl_bench.suite.jsonschema import render

ROOT = Path(__file__).parents[2]
jsonschema = pytest.importorskip("jsonschema")


@pytest.fixture(scope="module")
def validator():
    schema = json.loads((ROOT / "docs" / "suite.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_committed_schema_is_current(monkeypatch):
    monkeypatch.chdir(ROOT)
    committed = (ROOT / "docs" / "suite.schema.json").read_text()
    assert committed == render(build_registry()), "run: qarl-bench schema --out docs/suite.schema.json"


@pytest.mark.parametrize("suite", sorted((ROOT / "suites").glob("*.yaml")), ids=lambda p: p.name)
def test_the_suites_are_valid(validator, suite):
    errors = [f"{list(e.absolute_path)}: {e.message[:200]}"
              for e in validator.iter_errors(yaml.safe_load(suite.read_text()))]
    assert not errors


def test_an_algorithms_params_are_checked_by_its_name(validator):
    suite = {"name": "s", "environments": ["cartpole-swingup"],
             "algorithms": [{"name": "sac", "params": {"batch_size": 16}}]}
    assert validator.is_valid(suite)
    suite["algorithms"][0]["params"] = {"bach_size": 16}
    assert not validator.is_valid(suite)
    suite["algorithms"][0] = {"name": "qarl", "curriculum": {"name": "self-paced-gamma", "xi": 5}}
    assert validator.is_valid(suite)
    suite["algorithms"][0]["curriculum"]["kxi"] = 5
    assert not validator.is_valid(suite)


def test_schema_command_prints_it(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "qarl-bench suite"
