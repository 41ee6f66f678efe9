"""``wandb``: live learning curves in Weights & Biases while trials run (``qarl-bench run --live wandb``).

Off by default; needs the ``wandb`` extra. One W&B run per trial, named ``<environment>/<algorithm>/
seed<k>``, in the W&B group ``<environment>/<algorithm>`` (so W&B's grouping averages a configuration's
seeds), with the trial's resolved configuration as the run config; steps are the trial's env steps.
Files go under ``<run>/wandb``. The project is ``qarl-bench-<suite>`` unless ``WANDB_PROJECT`` is set;
every other W&B setting comes from W&B's own environment variables, e.g. ``WANDB_MODE=offline`` to log
without a network (``wandb sync <run>/wandb/offline-run-*`` uploads later).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from qarl_bench.api import ReporterComponent
from qarl_bench.errors import UserError
from qarl_bench.hookspecs import hookimpl


class WandbSink:
    def __init__(self, run_dir: Path):
        try:
            import wandb
        except ImportError:
            raise UserError("--live wandb needs Weights & Biases: pip install 'qarl-bench[wandb]'") from None
        self._wandb = wandb
        self.root = Path(run_dir)
        self.runs: dict[str, Any] = {}

    def _run(self, trial: Any):
        run = self.runs.get(trial.id)
        if run is None:
            self.root.mkdir(parents=True, exist_ok=True)
            group = f"{trial.env_id}/{trial.algorithm_label}"
            run = self.runs[trial.id] = self._wandb.init(
                project=os.environ.get("WANDB_PROJECT", f"qarl-bench-{trial.suite}"),
                dir=str(self.root), group=group, name=f"{group}/seed{trial.seed}", id=None,
                config=trial.to_json(), tags=[trial.profile], reinit="create_new",
                settings=self._wandb.Settings(console="off", x_disable_stats=True, silent=True),
            )
        return run

    def curve(self, trial: Any, iteration: int, counters: dict[str, Any],
              metrics: dict[str, float]) -> None:
        step = int(counters.get("env_steps") or iteration)
        self._run(trial).log({**metrics, "iteration": iteration}, step=step)

    def close(self) -> None:
        for run in self.runs.values():
            run.finish()
        self.runs.clear()


@hookimpl
def register_reporters(registry):
    registry.add_reporter(ReporterComponent(
        name="wandb",
        description="live learning curves in Weights & Biases while trials run (run --live wandb)",
        default=False,
        live=WandbSink,
    ))
