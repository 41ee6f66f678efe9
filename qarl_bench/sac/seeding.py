"""Per-seed random streams: every stream is derived from the trial's seed and a tag, never from its
position in the batch, so a seed's results do not depend on which other seeds share its batch.

A stream is ``np.random.SeedSequence(words)`` with ``words`` = the seed, then one or more 32-bit
words per tag. The host's named tags (``KNOWN_TAGS``: "protagonist", "adversary", "init", "update",
"act", "evaluate", "episodes", "curriculum", "physics") and integer tags are one word each, as they
always were. Any other string (a plugin's "pr-mdp") is three words: ``NAMED`` (2**32 - 1), then the
low and high 32-bit halves of ``blake2b(tag.encode("utf-8"), digest_size=8,
person=b"qarl-bench-tag")`` read little-endian. The built-ins' streams never contain the word
``NAMED`` (their seeds are below 2**32 - 1, a suite's below 2**31, and their tags below 2**16), so a
plugin's stream cannot coincide with any of them; the hash is stable across processes, machines and
Python versions (unlike ``hash()``).
"""

from __future__ import annotations

import hashlib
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


KNOWN_TAGS = tuple(_TAGS)
NAMED = 2**32 - 1
"""The word that opens a tag outside KNOWN_TAGS; no built-in stream contains it."""


def tag_words(tag: str | int) -> list[int]:
    """The 32-bit words one tag adds to a stream's SeedSequence entropy (see the module docstring)."""
    if isinstance(tag, str):
        if tag in _TAGS:
            return [_TAGS[tag]]
        digest = hashlib.blake2b(tag.encode("utf-8"), digest_size=8, person=b"qarl-bench-tag").digest()
        return [NAMED, int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:], "little")]
    return [int(tag)]


def stream_seed(seed: int, *tags: str | int) -> int:
    """A 63-bit integer that names the stream (seed, tags...) reproducibly; any string is a tag."""
    words = [int(seed)] + [w for t in tags for w in tag_words(t)]
    return int(np.random.SeedSequence(words).generate_state(1, np.uint64)[0] >> np.uint64(1))


def numpy_streams(seeds: Sequence[int], *tags: str | int) -> list[np.random.Generator]:
    """One numpy generator per seed for the purpose named by ``tags`` (any strings, e.g. "pr-mdp")."""
    return [np.random.default_rng(stream_seed(s, *tags)) for s in seeds]


def torch_streams(
    seeds: Sequence[int], *tags: str | int, device: str | torch.device = "cpu"
) -> list[torch.Generator]:
    """One torch generator per seed for the purpose named by ``tags`` (any strings)."""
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
