"""A run store rebuilt from a report's results.csv and manifest.json, for when the run's own store is
gone: ``python -m qarl_bench.report.from_csv REPORT_DIR RUN_DIR``, then ``qarl-bench report RUN_DIR``.

What results.csv holds comes back exactly: every trial's status and every evaluation point's return
mean, standard deviation and episode count. What it does not hold stays missing, never invented: the
per-episode returns, learning curves, counters (env steps, updates, wall and CPU time) and start
times. Each trial's configuration is the suite file's plan for that trial id when the file named in
the manifest still resolves to it, else the manifest's resolved suite blocks (budget, evaluation).
The store's meta says it was rebuilt (``rebuilt_from``), and the report's Setup says so.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path
from typing import Any

from qarl_bench.errors import UserError
from qarl_bench.store import EvalRow, RunFolder, Store


class _Planned:
    def __init__(self, row: dict[str, str], config: dict[str, Any]):
        self.id, self.suite, self.profile = row["trial_id"], row["suite"], row["profile"]
        self.env_id, self.algorithm_label = row["environment"], row["algorithm"]
        self.curriculum_label, self.seed = row["curriculum"], int(row["seed"])
        self._config = config

    def to_json(self) -> dict[str, Any]:
        return self._config


def _row(row: dict[str, str]) -> EvalRow:
    return EvalRow(
        row["evaluation"], int(row["point"]), row["parameter_1"] or None,
        float(row["value_1"]) if row["value_1"] else None, row["parameter_2"] or None,
        float(row["value_2"]) if row["value_2"] else None,
        (),  # the returns are not in results.csv
        return_mean=float(row["return_mean"]) if row["return_mean"] else None,
        return_std=float(row["return_std"]) if row["return_std"] else None,
        episodes=int(row["episodes"]) if row["episodes"] else 0)


def _planned_configs(manifest: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Trial id -> the suite file's configuration of it, when the file still resolves to the ids."""
    suite_file, profile = manifest.get("suite_file"), manifest.get("profile")
    if not suite_file or not Path(suite_file).is_file():
        return {}
    from qarl_bench.suite.resolve import resolve_file

    try:
        plan = resolve_file(suite_file, profile, overrides=manifest.get("overrides") or ())
    except Exception:  # noqa: BLE001 - a suite file that changed since: fall back to the manifest
        return {}
    return {t.id: t.to_json() for t in plan.trials}


def rebuild(report_dir: Path, run_dir: Path) -> dict[str, int]:
    """Write run_dir/results.sqlite from report_dir's results.csv and manifest.json."""
    csv_path, manifest_path = report_dir / "results.csv", report_dir / "manifest.json"
    try:
        with csv_path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        manifest = json.loads(manifest_path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise UserError(f"{report_dir}: needs results.csv and manifest.json ({e})") from None
    target = RunFolder(run_dir).store
    if target.exists():
        raise UserError(f"{target} exists: rebuild into an empty folder")
    resolved = manifest.get("resolved_suite") or {}
    fallback = {k: resolved[k] for k in ("budget", "evaluation") if k in resolved}
    planned = _planned_configs(manifest)
    run_dir.mkdir(parents=True, exist_ok=True)
    store = Store(target)
    try:
        store.set_meta("suite", manifest.get("suite"))
        store.set_meta("profile", manifest.get("profile"))
        store.set_meta("report", resolved.get("report") or {})
        store.set_meta("manifest", manifest)
        store.set_meta("rebuilt_from", {"results_csv": str(csv_path), "rows": len(rows),
                                        "configs": "suite file" if planned else "manifest"})
        trials: dict[str, dict[str, str]] = {}
        for row in rows:
            trials.setdefault(row["trial_id"], row)
        store.add_trials(_Planned(r, planned.get(tid, fallback)) for tid, r in trials.items())
        for tid, r in trials.items():
            if r["status"] in ("done", "failed"):
                store.finish(tid, r["status"] == "done", None, {})
        for row in rows:
            store.add_evaluation(row["trial_id"], _row(row))
        with store.db:  # finish() stamps the time of this rebuild: not the trial's
            store.db.execute("UPDATE trials SET finished = NULL")
    finally:
        store.close()
    RunFolder(run_dir).manifest.write_text(json.dumps(manifest, indent=2, sort_keys=True))
    return {"trials": len(trials), "rows": len(rows)}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m qarl_bench.report.from_csv REPORT_DIR RUN_DIR", file=sys.stderr)
        return 2
    try:
        counts = rebuild(Path(args[0]), Path(args[1]))
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{args[1]}: {counts['trials']} trials, {counts['rows']} evaluation rows from "
          f"{args[0]}/results.csv; then: qarl-bench report {args[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
