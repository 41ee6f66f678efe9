"""``tensorboard``: live learning curves while trials run (``qarl-bench run --live tensorboard``).

Off by default; needs the ``tensorboard`` extra. Writes one event folder per trial under
``<run>/tensorboard/<environment>/<algorithm>/seed<k>-<trial id>``, so that
``tensorboard --logdir runs/<name>/tensorboard`` compares algorithms per environment.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from qarl_bench.api import ReporterComponent
from qarl_bench.errors import UserError
from qarl_bench.hookspecs import hookimpl


class TensorBoardSink:
    def __init__(self, run_dir: Path):
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise UserError("--live tensorboard needs TensorBoard: pip install "
                            "'qarl-bench[tensorboard]'") from None
        self._writer_class = SummaryWriter
        self.root = Path(run_dir) / "tensorboard"
        self.writers: dict[str, Any] = {}

    def curve(self, trial: Any, iteration: int, counters: dict[str, Any],
              metrics: dict[str, float]) -> None:
        writer = self.writers.get(trial.id)
        if writer is None:
            folder = self.root / trial.env_id / trial.algorithm_label / f"seed{trial.seed}-{trial.id}"
            writer = self.writers[trial.id] = self._writer_class(log_dir=str(folder))
        step = counters.get("env_steps") or iteration
        for name, value in sorted(metrics.items()):
            writer.add_scalar(name, value, global_step=step)
        writer.flush()

    def close(self) -> None:
        for writer in self.writers.values():
            writer.close()
        self.writers.clear()


@hookimpl
def register_reporters(registry):
    registry.add_reporter(ReporterComponent(
        name="tensorboard",
        description="live learning curves in TensorBoard while trials run (run --live tensorboard)",
        default=False,
        live=TensorBoardSink,
    ))
