"""Seeding tags: the host's named tags keep their streams to the digit, any other string is a tag of
its own (a stable, documented hash) whose stream no built-in stream can equal."""

from __future__ import annotations

import hashlib
import itertools

import numpy as np
import pytest

from qarl_bench.sac import KNOWN_TAGS, numpy_streams, stream_seed, torch_streams
from qarl_bench.sac.seeding import NAMED, tag_words

# Written down from the seeding code before any string could be a tag: the built-ins' numbers rest on
# these streams, so they must never move.
BUILTIN_STREAMS = {
    (0, ("protagonist", "init")): 1754986109005806723,
    (3, ("adversary", "update")): 8621095816040916030,
    (7, ("episodes",)): 3388364812327219141,
    (1, ("physics",)): 8361197651180797811,
    (2, ("adversary", "evaluate")): 5676264752462764170,
    (5, ("protagonist", 41)): 37805816870576663,
    (0, ("curriculum",)): 1998827769305828864,
}


@pytest.mark.parametrize(("seed", "tags"), list(BUILTIN_STREAMS))
def test_the_built_in_tags_keep_their_streams(seed, tags):
    assert stream_seed(seed, *tags) == BUILTIN_STREAMS[seed, tags]


def test_any_string_is_a_tag_with_the_documented_hash():
    digest = hashlib.blake2b(b"pr-mdp", digest_size=8, person=b"qarl-bench-tag").digest()
    words = [NAMED, int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:], "little")]
    assert tag_words("pr-mdp") == words
    assert stream_seed(0, "pr-mdp") == int(
        np.random.SeedSequence([0, *words]).generate_state(1, np.uint64)[0] >> np.uint64(1))
    assert stream_seed(0, "pr-mdp") == 8055851909517614048  # the same on every machine and run
    a, b = numpy_streams([0, 3], "pr-mdp"), numpy_streams([3], "pr-mdp")
    assert a[1].uniform() == b[0].uniform()  # per seed, not per batch slot
    assert torch_streams([0], "pr-mdp", "act")[0].initial_seed() == stream_seed(0, "pr-mdp", "act")
    assert stream_seed(0, "pr-mdp") != stream_seed(0, "pr-mdp2") != stream_seed(1, "pr-mdp")


def test_a_new_tag_never_gives_a_built_in_stream():
    """Every built-in stream of seeds 0..19 (up to three tags: the named ones and SGLD's 41) differs
    from the plugin's streams; by construction (NAMED opens every new tag and no built-in word equals
    it) this holds for every seed below 2**32 - 1."""
    host = [*KNOWN_TAGS, 41]
    builtin = {stream_seed(s, *tags) for s in range(20) for n in (1, 2, 3)
               for tags in itertools.product(host, repeat=n)}
    plugin = {stream_seed(s, *tags) for s in range(20)
              for tags in (("pr-mdp",), ("protagonist", "pr-mdp"), ("pr-mdp", "act"), ("",))}
    assert not builtin & plugin
    assert all(w < NAMED for t in host for w in tag_words(t))
