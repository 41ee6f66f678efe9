"""Broken suites give exit 2 and every expected FILE:LINE:COL message, on one line each."""

import re
from pathlib import Path

import pytest

from qarl_bench.cli import main

BAD = sorted((Path(__file__).parent / "data" / "bad").glob("*.yaml"))


def expectations(path: Path) -> tuple[list[tuple[int, int, str]], str | None]:
    text = path.read_text()
    found = [(int(m[1]), int(m[2]), m[3].strip())
             for m in re.finditer(r"^# expect: (\d+):(\d+) (.*)$", text, re.M)]
    profile = re.search(r"^# profile: (\S+)$", text, re.M)
    if not text:
        found = [(1, 1, "the suite file is empty")]
    return found, profile[1] if profile else None


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_suite_is_located(path, capsys):
    expected, profile = expectations(path)
    assert expected, f"{path} declares no expectation"
    argv = ["validate", str(path)] + (["--profile", profile] if profile else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert all(line.startswith(f"{path}:") for line in lines), err
    assert "Traceback" not in err
    for line, col, text in expected:
        prefix = f"{path}:{line}:{col}: "
        assert any(l.startswith(prefix) and text in l for l in lines), (prefix, text, err)


def test_every_error_at_once(capsys):
    path = Path(__file__).parent / "data" / "bad" / "many_errors.yaml"
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) >= 3  # unknown key, unknown environment, unknown algorithm, missing name
    assert any("missing required key 'name'" in l for l in lines)
    assert any("unknown algorithm 'randomm'" in l for l in lines)


@pytest.mark.parametrize("target", ["missing.yaml", "."])
def test_missing_file_and_directory(tmp_path, capsys, target):
    path = tmp_path / target if target != "." else tmp_path
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{path}:1:1: ") and len(err.splitlines()) == 1


def test_unknown_profile(tmp_path, capsys):
    suite = tmp_path / "s.yaml"
    suite.write_text("name: s\nenvironments: [cartpole-swingup]\nalgorithms: [random]\n"
                     "profiles:\n  quick: {seeds: 1}\n")
    assert main(["validate", str(suite), "--profile", "quik"]) == 2
    err = capsys.readouterr().err
    assert f"{suite}:4:1: unknown profile 'quik' (did you mean 'quick'?)" in err


def test_good_suite(tmp_path, capsys):
    suite = tmp_path / "s.yaml"
    suite.write_text("name: s\nseeds: [3, 4]\nenvironments: [cartpole-swingup]\nalgorithms: [random]\n")
    assert main(["validate", str(suite)]) == 0
    assert "2 trials" in capsys.readouterr().out


def test_anchor_bomb_is_refused(tmp_path, capsys):
    lines = ['a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, 14):
        prev = f"a{i - 1}" if i > 1 else "a"
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*{prev}"] * 9) + "]")
    suite = tmp_path / "bomb.yaml"
    suite.write_text("\n".join(lines) + "\n")
    assert main(["validate", str(suite)]) == 2
    assert "aliases" in capsys.readouterr().err
