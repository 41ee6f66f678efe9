"""Hostile inputs: files that are not plain files, oversized ones, command-line values beyond a suite's
limits, and mutated suites (hypothesis). Each is a valid plan or exit 2 with located one-line errors;
none hangs, and none ends in a traceback."""

from __future__ import annotations

import copy
import os
import threading

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qarl_bench.cli import main
from qarl_bench.errors import SuiteError, UserError
from qarl_bench.registry import build_registry
from qarl_bench.suite.loader import MAX_BYTES, load_file, load_text
from qarl_bench.suite.resolve import resolve_document

GOOD = "name: s\nseeds: 1\nenvironments: [cartpole-swingup]\nalgorithms: [random]\n"


def validate(capsys, *argv: str) -> tuple[int, list[str]]:
    code = main(["validate", *argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err.strip().splitlines()


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "suite.yaml"
    os.mkfifo(fifo)
    errors: list[SuiteError] = []

    def read() -> None:
        try:
            load_file(fifo)
        except SuiteError as exc:
            errors.append(exc)

    reader = threading.Thread(target=read, daemon=True)  # a hang must not hang the test run
    reader.start()
    reader.join(timeout=120)
    assert not reader.is_alive(), "reading the suite waited on the FIFO"
    assert [str(e) for e in errors] == [f"{fifo}:1:1: is not a regular file (a suite is a plain file)"]


def test_a_symlink_to_a_device_is_refused(tmp_path, capsys):
    link = tmp_path / "suite.yaml"
    link.symlink_to("/dev/zero")
    code, lines = validate(capsys, str(link))
    assert code == 2 and lines == [f"{link}:1:1: is not a regular file (a suite is a plain file)"]


def test_a_huge_file_is_read_no_further_than_the_cap(tmp_path, capsys):
    big = tmp_path / "suite.yaml"
    with open(big, "wb") as f:  # sparse: 4 GiB claimed, nothing written
        f.truncate(4 * 2**30)
    code, lines = validate(capsys, str(big))
    assert code == 2 and lines == [f"{big}:1:1: file is larger than {MAX_BYTES} bytes"]


@pytest.mark.parametrize("value, message", [
    ('algorithms[0].label="ran\\e[31mdom"', "control character '\\x1b' in a string"),
    ("evaluation.grid=" + "[" * 1000 + "]" * 1000, "nested more than 32 levels deep"),
    ("description=[&a [x, x, x, x, x, x, x, x, x, x], &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a], "
     "&c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b], &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c], "
     "&e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d], [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]]",
     "more than 200000 entries"),
])
def test_set_values_have_a_suite_files_limits(tmp_path, capsys, value, message):
    suite = tmp_path / "s.yaml"
    suite.write_text(GOOD)
    code, lines = validate(capsys, str(suite), "--set", value)
    assert code == 2 and len(lines) == 1 and message in lines[0], lines


# --------------------------------------------------------------------------------------------------
# Mutated suites: valid, or SuiteError / UserError with located one-line problems
# --------------------------------------------------------------------------------------------------

BASES = [
    {"name": "s", "seeds": 2, "budget": {"iterations": 2, "episodes_per_phase": 1, "horizon": 10},
     "environments": [{"preset": "cartpole-swingup",
                       "robustness": {"pole_mass": {"points": 3}, "cart_mass": {"range": [0.5, 1.5]}}}],
     "algorithms": ["random", {"name": "sac", "params": {"tau": 0.01, "hidden": [8]}}],
     "evaluation": {"episodes": 2, "grid": ["pole_mass", "cart_mass"]},
     "report": {"reference": "random", "formats": ["markdown"]}},
    {"name": "t", "seeds": [0, 3],
     "environments": ["pendulum-swingup", {"dm_control": "cartpole/balance", "id": "cb",
                                           "adversary": {"bodies": {"pole_1": ["x"]}, "bound": 1.0}}],
     "algorithms": [{"name": "qarl", "curriculum": {"name": "self-paced-gamma", "params": {"xi": 1}}},
                    {"name": "rarl", "environments": ["cb"]}],
     "include": [{"environment": "cb"}, {"algorithm": "qarl", "seed": 0}],
     "profiles": {"quick": {"seeds": 1, "budget": {"iterations": 1}}}},
]

LEAVES = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**40, max_value=10**40),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.lists(st.integers(min_value=-5, max_value=5), max_size=3),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=2),
    st.sampled_from(["random", "sac", "qarl", "self-paced-gamma", "cartpole-swingup", "pole_mass",
                     "quick", "default", "../x", "", " ", "a/b", [9, 3], [1, 1], {"points": 1},
                     {"kind": "mass", "range": [0, 1]}, 10**12, 2**31, -1, 0]),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, prefix + (i,))


def _mutate(data, draw):
    paths = [p for p in _paths(data) if p]
    path = draw(st.sampled_from(paths))
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    key = path[-1]
    op = draw(st.sampled_from(["replace", "replace", "delete", "unknown key", "wrap"]))
    if op == "replace":  # a copy: a later mutation must not change the strategy's own values
        parent[key] = copy.deepcopy(draw(LEAVES))
    elif op == "delete":
        del parent[key]
    elif op == "unknown key" and isinstance(parent, dict):
        parent[draw(st.text(min_size=1, max_size=8))] = copy.deepcopy(draw(LEAVES))
    else:
        parent[key] = [parent[key]]


def _check(text: str) -> None:
    """Resolving ``text`` gives a plan or located one-line problems, nothing else."""
    try:
        doc = load_text(text, "<fuzz>")
        profiles = doc.data.get("profiles")
        for profile in [None, *(profiles if isinstance(profiles, dict) else [])]:
            resolve_document(doc, profile if isinstance(profile, str) else None, build_registry())
    except SuiteError as exc:
        assert exc.problems
        for p in exc.problems:
            assert p.file == "<fuzz>" and p.line >= 1 and p.col >= 1, p
            assert "\n" not in p.message and p.message, p
    except UserError as exc:
        assert "\n" not in str(exc)


PIECES = ["[", "]", "{", "}", ":", "-", "&a", "*a", "!!python/name:os.system", "\t", "\x00", "\x1b", "'",
          '"', "\n  ", "---\n", ".inf", "1e400", "<<: *a"]
FUZZ = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(st.data())
def test_mutated_suites_resolve_or_are_located(data):
    suite = copy.deepcopy(data.draw(st.sampled_from(BASES)))
    for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
        _mutate(suite, data.draw)
    _check(yaml.safe_dump(suite, sort_keys=False))


@FUZZ
@given(st.data())
def test_mutated_suite_text_loads_or_is_located(data):
    text = yaml.safe_dump(data.draw(st.sampled_from(BASES)), sort_keys=False, default_flow_style=None)
    for _ in range(data.draw(st.integers(min_value=1, max_value=4))):
        at = data.draw(st.integers(min_value=0, max_value=len(text)))
        piece = data.draw(st.one_of(st.sampled_from(PIECES), st.text(max_size=3)))
        cut = data.draw(st.integers(min_value=0, max_value=3))
        text = text[:at] + piece + text[at + cut:]
    _check(text)
