"""The trial ids of every profile of every committed suite, pinned: a refactoring or a new option that
changes an id (and so orphans every stored result of it) fails here. A deliberate change rewrites the
pins with ``python tests/suite/test_trial_ids.py --write`` in the same commit, which then says why.

Each entry is (number of trials, sha256 of the sorted ids, one per line)."""

import hashlib
import json
import sys
from pathlib import Path

import pytest

from qarl_bench.suite.loader import load_file
from qarl_bench.suite.plan import Plan, Trial
from qarl_bench.suite.resolve import resolve_file

ROOT = Path(__file__).parents[2]
PINS = Path(__file__).parent / "data" / "trial_ids.json"


def plans() -> dict[str, Plan]:
    return {f"{suite.name}:{profile or 'default'}": resolve_file(suite, profile)
            for suite in sorted((ROOT / "suites").glob("*.yaml"))
            for profile in [None, *load_file(suite).data.get("profiles", {})]}


def current(found: dict[str, Plan] | None = None) -> dict[str, list]:
    out = {}
    for key, plan in (found or plans()).items():
        ids = sorted(t.id for t in plan.trials)
        out[key] = [len(ids), hashlib.sha256("\n".join(ids).encode()).hexdigest()]
    return out


@pytest.fixture(scope="module")
def every_plan():
    return plans()


@pytest.fixture(scope="module")
def ids(every_plan):
    return current(every_plan)


def test_stored_configurations_read_back_to_the_same_trial(every_plan):
    """What the store keeps of a trial (``trials.config``) reads back into a Trial whose stored JSON,
    id and evaluation id are those it was written with: a resume and a report of an old store see
    the trial it ran."""
    for key, plan in every_plan.items():
        for trial in plan.trials:
            stored = json.loads(json.dumps(trial.to_json(), sort_keys=True))
            back = Trial.from_json(stored)
            assert back.to_json() == stored, key
            assert (back.id, back.evaluation_id, back.horizon) == \
                (trial.id, trial.evaluation_id, trial.horizon), key


def test_every_profile_is_pinned(ids):
    assert sorted(ids) == sorted(json.loads(PINS.read_text()))


@pytest.mark.parametrize("key", sorted(json.loads(PINS.read_text())))
def test_trial_ids_are_unchanged(ids, key):
    assert ids.get(key) == json.loads(PINS.read_text())[key], (
        f"{key}: the trial ids changed; if that is deliberate, rerun "
        "`python tests/suite/test_trial_ids.py --write` and say why in the commit")


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    PINS.write_text(json.dumps(current(), indent=1, sort_keys=True) + "\n")
