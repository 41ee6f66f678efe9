"""A replay buffer per seed, all K of them in one tensor (K, capacity, row) on the device.

A row is one transition laid out flat: [obs, action, reward, next_obs, done, temperature] (where
each lies: ``sac.layout.RowLayout``, the one place that says it; ``make_rows`` and the rollouts
follow it). Storing it as one row makes inserting a step of K environments one indexed write and
sampling a batch one gather. The K seeds insert together (the training rollouts keep them in
lockstep), so one write position serves all of them; sampling draws each seed's indices from that
seed's own generator.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from qarl_bench.sac.layout import RowLayout


@dataclass
class Batch:
    obs: torch.Tensor  # (K, B, O)
    action: torch.Tensor  # (K, B, A)
    reward: torch.Tensor  # (K, B)
    next_obs: torch.Tensor  # (K, B, O)
    done: torch.Tensor  # (K, B): 1 where the episode terminated (no bootstrap)
    temperature: torch.Tensor  # (K, B): the entropy temperature stored with the transition


class ReplayBuffer:
    def __init__(self, k: int, capacity: int, obs_dim: int, act_dim: int, device: torch.device):
        self.k, self.capacity, self.obs_dim, self.act_dim = k, capacity, obs_dim, act_dim
        self.layout = RowLayout(obs_dim, act_dim)
        self.row_dim = self.layout.width
        self.device = torch.device(device)
        self.data = torch.zeros(k, capacity, self.row_dim, device=self.device)
        self.pos = 0
        self.size = 0
        self._seeds = torch.arange(k, device=self.device).unsqueeze(1)

    def add(self, rows: torch.Tensor) -> None:
        """Insert one transition per seed: rows (K, row_dim), laid out as ``make_rows`` does."""
        self.data[:, self.pos] = rows
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, generators: Sequence[torch.Generator]) -> Batch:
        return self.gather(self.sample_index(batch_size, generators))

    def sample_index(self, batch_size: int, generators: Sequence[torch.Generator]) -> torch.Tensor:
        """(K, batch_size) row indices, seed k's drawn from ``generators[k]`` alone, on the device."""
        return torch.stack(
            [torch.randint(self.size, (batch_size,), generator=g, device=self.device)
             for g in generators]
        )

    def gather(self, index: torch.Tensor) -> Batch:
        """The transitions at ``index`` (K, B): one gather, split into views by field."""
        rows = self.data[self._seeds, index]
        layout = self.layout
        return Batch(
            obs=rows[..., : layout.obs],
            action=rows[..., layout.action],
            reward=rows[..., layout.reward],
            next_obs=rows[..., layout.next_obs],
            done=rows[..., layout.done],
            temperature=rows[..., layout.temperature],
        )

    def state_dict(self) -> dict[str, Any]:
        return {"data": self.data[:, : self.size].cpu().clone(), "pos": self.pos, "size": self.size}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        size = state["size"]
        if size > self.capacity or state["data"].shape[0] != self.k:
            raise ValueError(
                f"replay buffer of shape {tuple(state['data'].shape)} does not fit "
                f"(K={self.k}, capacity={self.capacity})"
            )
        self.data.zero_()
        self.data[:, :size] = state["data"].to(self.device)
        self.pos, self.size = state["pos"], size


def make_rows(
    obs: np.ndarray,
    action: np.ndarray,
    reward: np.ndarray,
    next_obs: np.ndarray,
    done: np.ndarray,
    temperature: np.ndarray,
) -> np.ndarray:
    """Lay K transitions out as buffer rows: (K, O), (K, A), (K,), (K, O), (K,), (K,) -> (K, row)."""
    return np.concatenate(
        [obs, action, reward[:, None], next_obs, done[:, None], temperature[:, None]], axis=1,
        dtype=np.float32,
    )
