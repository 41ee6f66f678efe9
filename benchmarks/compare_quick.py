"""Compare a fresh quick-profile report with the committed example, to the digit where that is fair.

    python benchmarks/compare_quick.py FRESH_REPORT_DIR [COMMITTED_REPORT_DIR]

Each folder holds a report's results.csv and the run's manifest.json (``qarl-bench report`` copies
it); COMMITTED_REPORT_DIR defaults to reports/mujoco-quick. MKL and oneDNN pick their kernels by the
CPU's vector instruction set, so an AVX-512 machine computes other last digits than an AVX2 one. When
both manifests record the same instruction set (``host.instruction_set.vector``), every cell of every
row must be equal as text; otherwise the trial ids and the set of rows (trial, evaluation, point,
parameters) must be equal, and the log says why the digits were not compared.

Exit 0: equal; 1: a difference (the first rows that differ are printed); 2: a file is missing or is
not a results.csv.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

KEY = ("trial_id", "evaluation", "point", "parameter_1", "value_1", "parameter_2", "value_2")
SHOWN = 5  # differing rows printed


class BadInput(Exception):
    pass


def read_rows(folder: Path) -> tuple[list[str], list[dict[str, str]]]:
    path = folder / "results.csv"
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            rows = list(reader)
            columns = list(reader.fieldnames or [])
    except OSError as e:
        raise BadInput(f"{path}: {e.strerror or e}") from None
    missing = [k for k in KEY if k not in columns]
    if missing:
        raise BadInput(f"{path}: not a results.csv (no column {', '.join(missing)})")
    return columns, rows


def vector_set(folder: Path) -> str | None:
    """The manifest's recorded vector instruction set, None when not recorded."""
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    found = ((manifest.get("host") or {}).get("instruction_set") or {}).get("vector")
    return str(found) if found else None


def _key(row: dict[str, str]) -> tuple[str, ...]:
    return tuple(row.get(k, "") for k in KEY)


def _show_key(key: tuple[str, ...]) -> str:
    return " ".join(f"{k}={v}" for k, v in zip(KEY, key, strict=True) if v)


def compare(fresh: Path, committed: Path, out=sys.stdout) -> int:
    fresh_columns, fresh_rows = read_rows(fresh)
    committed_columns, committed_rows = read_rows(committed)
    problems: list[str] = []
    if fresh_columns != committed_columns:
        problems.append(f"columns differ: committed {committed_columns}, fresh {fresh_columns}")
    ids = {r["trial_id"] for r in committed_rows}, {r["trial_id"] for r in fresh_rows}
    if ids[0] != ids[1]:
        problems.append(f"trial ids differ: only committed {sorted(ids[0] - ids[1])[:SHOWN]}, "
                        f"only fresh {sorted(ids[1] - ids[0])[:SHOWN]} "
                        f"({len(ids[0] - ids[1])} and {len(ids[1] - ids[0])} in all)")
    by_key = {_key(r): r for r in committed_rows}, {_key(r): r for r in fresh_rows}
    only_committed = sorted(set(by_key[0]) - set(by_key[1]))
    only_fresh = sorted(set(by_key[1]) - set(by_key[0]))
    for name, keys in (("only in the committed", only_committed), ("only in the fresh", only_fresh)):
        if keys:
            problems.append(f"{len(keys)} row(s) {name} results.csv, first: "
                            + "; ".join(_show_key(k) for k in keys[:SHOWN]))
    isa = vector_set(committed), vector_set(fresh)
    digits = isa[0] is not None and isa[0] == isa[1]
    compared = 0
    if digits:
        differing = []
        for key in sorted(set(by_key[0]) & set(by_key[1])):
            old, new = by_key[0][key], by_key[1][key]
            compared += 1
            cells = [c for c in committed_columns if old.get(c) != new.get(c)]
            if cells:
                differing.append((key, cells, old, new))
        if differing:
            lines = [f"{len(differing)} of {compared} row(s) differ in their digits; first:"]
            for key, cells, old, new in differing[:SHOWN]:
                lines.append(f"  {_show_key(key)}")
                lines += [f"    {c}: committed {old.get(c)!r}, fresh {new.get(c)!r}" for c in cells]
            problems.append("\n".join(lines))
        how = f"digits compared in {compared} rows (both manifests: instruction set {isa[0]})"
    else:
        why = ("the committed manifest records no instruction set" if isa[0] is None else
               "the fresh manifest records no instruction set" if isa[1] is None else
               f"the instruction sets differ (committed {isa[0]}, fresh {isa[1]}): MKL and oneDNN "
               "pick other kernels, so other last digits are expected")
        how = f"digits NOT compared: {why}; trial ids and the row set compared"
    if problems:
        print(f"compare_quick: {committed} and {fresh} differ ({how}):", file=out)
        for p in problems:
            print(f"- {p}", file=out)
        return 1
    print(f"compare_quick: {len(fresh_rows)} rows of {len(ids[1])} trials equal; {how}.", file=out)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fresh", type=Path, help="the fresh report's folder")
    parser.add_argument("committed", type=Path, nargs="?", default=Path("reports/mujoco-quick"),
                        help="the committed report's folder (default: reports/mujoco-quick)")
    args = parser.parse_args(argv)
    try:
        return compare(args.fresh, args.committed)
    except BadInput as e:
        print(f"compare_quick: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
