"""Per-seed random streams: every stream is derived from the trial's seed and a tag, never from its
position in the batch, so a seed's results do not depend on which other seeds share its batch."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

_TAGS = {
    "protagonist": 1,
    "adversary": 2,
    "init": 11,
    "update": 12,
    "act": 13,
    "evaluate": 14,
    "episodes": 21,
    "curriculum": 22,
    "physics": 23,  # the physical parameters a domain-randomizing algorithm draws
}


def stream_seed(seed: int, *tags: str | int) -> int:
    """A 63-bit integer that names the stream (seed, tags...) reproducibly."""
    words = [int(seed)] + [_TAGS[t] if isinstance(t, str) else int(t) for t in tags]
    return int(np.random.SeedSequence(words).generate_state(1, np.uint64)[0] >> np.uint64(1))


def numpy_streams(seeds: Sequence[int], *tags: str | int) -> list[np.random.Generator]:
    return [np.random.default_rng(stream_seed(s, *tags)) for s in seeds]


def torch_streams(
    seeds: Sequence[int], *tags: str | int, device: str | torch.device = "cpu"
) -> list[torch.Generator]:
    return [torch.Generator(device=device).manual_seed(stream_seed(s, *tags)) for s in seeds]


def per_seed_randn(
    generators: Sequence[torch.Generator], shape: tuple[int, ...], device: torch.device
) -> torch.Tensor:
    """Standard normal noise of shape (K, *shape), row k drawn from generator k alone."""
    return torch.stack([torch.randn(shape, generator=g, device=device) for g in generators])


def torch_states(generators: Sequence[torch.Generator]) -> list[torch.Tensor]:
    return [g.get_state() for g in generators]


def load_torch_states(generators: Sequence[torch.Generator], states: Sequence[Any]) -> None:
    for g, s in zip(generators, states, strict=True):
        g.set_state(s.cpu() if isinstance(s, torch.Tensor) else s)


def numpy_states(generators: Sequence[np.random.Generator]) -> list[dict[str, Any]]:
    return [g.bit_generator.state for g in generators]


def load_numpy_states(generators: Sequence[np.random.Generator], states: Sequence[Any]) -> None:
    for g, s in zip(generators, states, strict=True):
        g.bit_generator.state = s
