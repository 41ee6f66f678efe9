"""Steps per second of the bare simulators against the same steps through qarl-bench's wrapper.

    python benchmarks/env_overhead.py [--steps 20000] [--repeats 3]

Bare: dm_control's ``Environment.step`` (cheetah-run) and gymnasium's unwrapped ``step``
(HalfCheetah-v5), random protagonist actions generated beforehand, reset every 500 steps. Wrapper:
``TwoPlayerEnv.step`` of the preset with the same actions and a zero adversary action (written to
``xfrc_applied`` every step), which gives the bare simulator's trajectory bit for bit, so the ratio is
the wrapper's own cost. A third figure, with a random adversary, is for information only: forces change
the physics (contacts), not just the wrapper's work. Rates are per second of this process's CPU
time (the machine is shared, so wall time measures the neighbours too); each figure is the best of
``repeats`` interleaved runs.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import suite  # noqa: E402

from qarl_bench import envs  # noqa: E402

HORIZON = 500


def _rate(step, reset, actions: np.ndarray) -> float:
    reset()
    start = time.process_time()
    for t, action in enumerate(actions):
        step(t, action)
        if (t + 1) % HORIZON == 0:
            reset()
    return len(actions) / (time.process_time() - start)


def bare_dm_control(actions):
    env = suite.load("cheetah", "run", task_kwargs={"random": 0})
    return _rate(lambda t, a: env.step(a), env.reset, actions)


def bare_gymnasium(actions):
    env = gymnasium.make("HalfCheetah-v5").unwrapped
    return _rate(lambda t, a: env.step(a), lambda: env.reset(seed=0), actions)


def wrapped(name, actions, adversary):
    env = envs.load(name, horizon=HORIZON)
    return _rate(lambda t, a: env.step(a, adversary[t]), lambda: env.reset(0), actions)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    cases = {
        "dm_control cheetah-run": (bare_dm_control, "cheetah-run", 6, 6),
        "gymnasium HalfCheetah-v5": (bare_gymnasium, "gym-halfcheetah-torso", 6, 2),
    }
    results = {}
    for label, (bare, preset, dim, adv_dim) in cases.items():
        actions = rng.uniform(-1, 1, (args.steps, dim))
        adversary = rng.uniform(-1, 1, (args.steps, adv_dim))
        rates: dict[str, list[float]] = {"bare": [], "zero": [], "random": []}
        for _ in range(args.repeats):
            rates["bare"].append(bare(actions))
            rates["zero"].append(wrapped(preset, actions, np.zeros_like(adversary)))
            rates["random"].append(wrapped(preset, actions, adversary))
        b, w, r = (max(rates[k]) for k in ("bare", "zero", "random"))
        print(f"{label}: bare {b:.0f} steps/s; wrapper ({preset}, zero adversary) {w:.0f} steps/s, "
              f"ratio {w / b:.3f}, time overhead {b / w - 1:+.1%}; random adversary {r:.0f} steps/s")
        results[label] = w / b
    return results


if __name__ == "__main__":
    main()
