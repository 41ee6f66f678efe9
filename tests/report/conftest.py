"""A small run store written by hand through the Store: two environments, three algorithms, three
seeds, every evaluation kind, one failed and one pending trial."""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from qarl_bench.store import Store

ENVS = {"cartpole-swingup": {"pole_mass": [0.05, 0.1, 0.15], "cart_mass": [0.5, 1.5]},
        "walker-walk": {"torso_mass": [5.0, 10.0, 15.0], "friction": [0.1, 0.7]}}
ALGORITHMS = {"sac": 100.0, "qarl": 120.0, "rarl": 90.0}
SEEDS = (0, 1, 2)
FAILED = ("walker-walk", "rarl", 2)
PENDING = ("cartpole-swingup", "rarl", 2)


def trial_id(env: str, alg: str, seed: int) -> str:
    return f"{env}-{alg}-{seed}"


def nominal_returns(env: str, alg: str, seed: int) -> list[float]:
    base = ALGORITHMS[alg] * (1 if env == "cartpole-swingup" else 2)
    return [base + 10 * seed + e for e in (-1.0, 0.0, 1.0)]


def point_returns(env, alg, seed, shift: float) -> list[float]:
    return [r - shift for r in nominal_returns(env, alg, seed)]


@dataclass(frozen=True)
class Planned:
    """What the store keeps of a planned trial."""

    id: str
    suite: str
    profile: str
    env_id: str
    algorithm_label: str
    curriculum_label: str
    seed: int

    def to_json(self) -> dict:
        return {}


COUNTERS = {"env_steps": 4000, "updates": 1300, "wall_s": 12.5}


def write_store(path, suite="mujoco", profile="quick", report=None, envs=ENVS):
    store = Store(path)
    if report is not None:
        store.set_meta("report", report)
    store.set_meta("suite", suite)
    store.set_meta("profile", profile)

    def evaluation(tid, kind, point, p1, v1, p2, v2, returns):
        store.add_evaluation(tid, SimpleNamespace(
            kind=kind, point=point, parameter_1=p1, value_1=v1, parameter_2=p2, value_2=v2,
            returns=returns, return_mean=float(np.mean(returns)), return_std=float(np.std(returns)),
            episodes=len(returns)))

    for env, params in envs.items():
        for alg in ALGORITHMS:
            for seed in SEEDS:
                tid = trial_id(env, alg, seed)
                curriculum = "self-paced-gamma" if alg == "qarl" else ""
                store.add_trials([Planned(tid, suite, profile, env, alg, curriculum, seed)])
                if (env, alg, seed) == PENDING:
                    continue
                failed = (env, alg, seed) == FAILED
                store.finish(tid, not failed,
                             "Traceback...\nRuntimeError: simulation diverged" if failed else None,
                             COUNTERS)
                # the failed trial got as far as its nominal point: real rows, not to be counted
                evaluation(tid, "nominal", 0, None, None, None, None,
                           nominal_returns(env, alg, seed))
                if failed:
                    continue
                if alg != "sac":
                    evaluation(tid, "adversary", 0, None, None, None, None,
                               point_returns(env, alg, seed, 30.0))
                if alg == "qarl":
                    evaluation(tid, "best_response", 0, None, None, None, None,
                               point_returns(env, alg, seed, 50.0))
                point = 0
                for name in sorted(params):
                    for j, v in enumerate(params[name]):
                        evaluation(tid, "sweep", point, name, v, None, None,
                                   point_returns(env, alg, seed, 5.0 * j))
                        point += 1
                (p1, v1s), (p2, v2s) = list(params.items())
                for i, a in enumerate(v1s):
                    for j, b in enumerate(v2s):
                        evaluation(tid, "grid", i * len(v2s) + j, p1, a, p2, b,
                                   point_returns(env, alg, seed, 4.0 * i + 2.0 * j))
                for it in range(4):
                    curve = {"return/nominal": 10.0 * it + seed}
                    if alg != "sac":
                        curve["return/adversary"] = 8.0 * it + seed
                    if alg == "qarl":
                        curve["curriculum/mean"] = 0.05 - 0.01 * it
                        # the teacher's attempts, cumulative: accepted at 1 and 3, rejected at 2
                        curve["curriculum/accepted"] = float((it >= 1) + (it >= 3))
                        curve["curriculum/rejected"] = float(it >= 2)
                        curve["curriculum/below_xi"] = 0.0
                    store.add_curve(tid, it, {"env_steps": 1000 * (it + 1), "updates": 300 * (it + 1),
                                              "wall_s": 3.0 * it}, curve)
    store.close()


@pytest.fixture
def run_dir(tmp_path):
    folder = tmp_path / "mujoco-quick"
    folder.mkdir()
    write_store(folder / "results.sqlite")
    return folder


@pytest.fixture(scope="session")
def shared_run_dir(tmp_path_factory):
    """One store for the tests that only read it (session-wide: written once)."""
    folder = tmp_path_factory.mktemp("runs") / "mujoco-quick"
    folder.mkdir()
    write_store(folder / "results.sqlite")
    return folder


@pytest.fixture
def make_store():
    return write_store


@pytest.fixture(scope="session")
def registry():
    """The built-ins a report uses: metrics, reporters, and the environments its figures and tables
    read the stored trials' models from (no installed or local plugin)."""
    from qarl_bench.builtins import adversaries, environments, metrics, reporters
    from qarl_bench.testing import registry_of

    return registry_of(adversaries, environments, metrics, reporters)
