"""The live Weights & Biases reporter, offline: one W&B run per trial with every stored curve point."""

import json
import struct
import textwrap
import time
from pathlib import Path

import pytest

pytest.importorskip("wandb")


def _records(path: Path):
    """The records of an offline ``.wandb`` file (LevelDB log blocks of protobuf records)."""
    from wandb.proto import wandb_internal_pb2 as pb

    data, pos, block, buf = path.read_bytes(), 7, 32768, b""
    while pos + 7 <= len(data):
        left = block - pos % block
        if left < 7:
            pos += left
            continue
        _, length, kind = struct.unpack("<IHB", data[pos:pos + 7])
        if length == 0 and kind == 0:
            pos += left
            continue
        chunk, pos = data[pos + 7:pos + 7 + length], pos + 7 + length
        buf = chunk if kind in (1, 2) else buf + chunk
        if kind in (1, 4):
            record = pb.Record()
            record.ParseFromString(buf)
            yield record


def _finished(run: Path, n: int, timeout: float = 120.0) -> list[list]:
    """The records of the run's ``n`` offline files once each holds its exit record: W&B's service
    process may still be writing a file when ``finish`` returns, on a loaded machine."""
    deadline = time.monotonic() + timeout
    while True:
        files = sorted((run / "wandb").glob("offline-run-*/run-*.wandb"))
        try:
            records = [list(_records(f)) for f in files]
        except Exception:  # noqa: BLE001 - a record half written: not yet
            records = []
        if len(files) == n and len(records) == n and all(
                any(r.WhichOneof("record_type") == "exit" for r in rs) for rs in records):
            return records
        assert time.monotonic() < deadline, f"{n} finished offline W&B files after {timeout:.0f} s"
        time.sleep(0.05)


def test_offline_runs_hold_the_stored_curves(tmp_path, monkeypatch):
    from qarl_bench.run.driver import run_plan
    from qarl_bench.store import Store
    from qarl_bench.suite.resolve import resolve_file

    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    suite = tmp_path / "s.yaml"
    suite.write_text(textwrap.dedent("""
        name: s
        seeds: 2
        budget: {iterations: 3, episodes_per_phase: 1, horizon: 20, checkpoint_every: 1}
        environments: [cartpole-swingup]
        algorithms: [random]
        evaluation: {episodes: 1, sweeps: false, grid: false, curve_episodes: 1}
    """))
    run = tmp_path / "run"
    summary = run_plan(resolve_file(suite), run, executor="inline", live=False,
                       live_reporters=("wandb",))
    assert summary.exit_code == 0
    store = Store(run / "results.sqlite", readonly=True)
    trials = {r["id"]: r for r in store.rows("trials")}
    for records in _finished(run, 2):  # one W&B run per trial
        meta = next(r.run for r in records if r.WhichOneof("record_type") == "run")
        config = {i.key: json.loads(i.value_json) for i in meta.config.update}
        trial = trials[config["id"]]
        assert meta.run_group == "cartpole-swingup/random"
        assert meta.display_name == f"cartpole-swingup/random/seed{trial['seed']}"
        history = [{i.key or "/".join(i.nested_key): json.loads(i.value_json) for i in r.history.item}
                   for r in records if r.WhichOneof("record_type") == "history"]
        logged = [(h["_step"], h["return/nominal"]) for h in history if "return/nominal" in h]
        stored = sorted((r["env_steps"], r["value"]) for r in store.rows("curves")
                        if r["trial_id"] == trial["id"] and r["metric"] == "return/nominal")
        assert [s for s, _ in logged] == [s for s, _ in stored] and len(logged) == 3
        assert [v for _, v in logged] == pytest.approx([v for _, v in stored])
