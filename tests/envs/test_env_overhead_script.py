"""The overhead benchmark runs (tiny) and reports one ratio per simulator."""

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).parents[2] / "benchmarks" / "env_overhead.py"


def test_env_overhead_benchmark_runs(capsys):
    spec = importlib.util.spec_from_file_location("env_overhead", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ratios = module.main(["--steps", "600", "--repeats", "1"])
    assert set(ratios) == {"dm_control cheetah-run", "gymnasium HalfCheetah-v5"}
    assert all(r > 0 for r in ratios.values())
    assert "steps/s" in capsys.readouterr().out
