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
from qarl_bench.suite.resolve import resolve_file

ROOT = Path(__file__).parents[2]
PINS = Path(__file__).parent / "data" / "trial_ids.json"


def current() -> dict[str, list]:
    found = {}
    for suite in sorted((ROOT / "suites").glob("*.yaml")):
        for profile in [None, *load_file(suite).data.get("profiles", {})]:
            ids = sorted(t.id for t in resolve_file(suite, profile).trials)
            found[f"{suite.name}:{profile or 'default'}"] = [
                len(ids), hashlib.sha256("\n".join(ids).encode()).hexdigest()]
    return found


@pytest.fixture(scope="module")
def ids():
    return current()


def test_every_profile_is_pinned(ids):
    assert sorted(ids) == sorted(json.loads(PINS.read_text()))


@pytest.mark.parametrize("key", sorted(json.loads(PINS.read_text())))
def test_trial_ids_are_unchanged(ids, key):
    assert ids.get(key) == json.loads(PINS.read_text())[key], (
        f"{key}: the trial ids changed; if that is deliberate, rerun "
        "`python tests/suite/test_trial_ids.py --write` and say why in the commit")


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    PINS.write_text(json.dumps(current(), indent=1, sort_keys=True) + "\n")
