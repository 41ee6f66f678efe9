"""The final evaluation: points, paired episode seeds, perturb/restore, resume and best response."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from qarl_bench.api import (
    AdversaryDecl,
    AgentContext,
    Budget,
    EnvironmentDecl,
    EnvSpec,
    PerturbationDecl,
    TwoPlayerEnv,
)
from qarl_bench.builtins.random_agent import RandomAgent, RandomParams
from qarl_bench.errors import UserError
from qarl_bench.run.evaluation import episode_seeds, evaluate
from qarl_bench.run.rollout import run_episodes
from qarl_bench.suite.points import count_points, env_steps, plan_points
from qarl_bench.suite.schema import BestResponseConfig, EvaluationConfig

HORIZON = 4


class LinearEnv(TwoPlayerEnv):
    """Reward per step = 1 + mass + 10 * friction - adversary push; the seed only moves the start.

    So an episode's return is HORIZON * (1 + mass + 10 * friction - push) + seed / 2**31, which the
    tests compute by hand.
    """

    NOMINAL = {"mass": 1.0, "friction": 0.5}

    def __init__(self, fail_when_perturbed: bool = False):
        self.spec = EnvSpec(obs_dim=2, protagonist_action_dim=1, adversary_action_dim=2,
                            horizon=HORIZON, gamma=0.99)
        self.values = dict(self.NOMINAL)
        self.fail_when_perturbed = fail_when_perturbed
        self.perturbed = False
        self.restores = 0
        self.resets: list[int] = []
        self.closed = False

    def reset(self, seed: int) -> np.ndarray:
        self.resets.append(seed)
        self.t, self.bonus = 0, seed / 2**31
        return np.zeros(2)

    def step(self, protagonist_action, adversary_action):
        if self.fail_when_perturbed and self.perturbed:
            raise RuntimeError("simulation diverged")
        push = 0.0 if adversary_action is None else float(np.sum(adversary_action))
        r = 1 + self.values["mass"] + 10 * self.values["friction"] - push + self.bonus
        self.t, self.bonus = self.t + 1, 0.0
        return np.full(2, self.t, dtype=float), r, False, self.t >= HORIZON

    def perturb(self, values):
        self.values.update(values)
        self.perturbed = True

    def restore(self):
        self.values = dict(self.NOMINAL)
        self.perturbed = False
        self.restores += 1

    def close(self):
        self.closed = True


def expected(seed: int, mass=1.0, friction=0.5, push=0.0) -> float:
    return HORIZON * (1 + mass + 10 * friction - push) + seed / 2**31


class ConstantPolicy:
    def __init__(self, value: float, dim: int = 2):
        self.value, self.dim = value, dim

    def act(self, obs, deterministic):
        return np.full((len(obs), self.dim), self.value)


class AgentWithAdversary(RandomAgent):
    def adversary(self):
        return ConstantPolicy(0.25)


DECL = EnvironmentDecl(
    id="linear",
    component="test",
    task="linear",
    adversary=AdversaryDecl(bodies={"pole": ("x", "z")}),
    robustness={
        "mass": PerturbationDecl(kind="mass", body="pole", range=(0.5, 1.5), points=3),
        "friction": PerturbationDecl(kind="friction", range=(0.1, 0.3), points=2),
    },
)


def make_agent(k: int, cls=RandomAgent, factory=LinearEnv):
    ctx = AgentContext(spec=LinearEnv().spec, make_env=factory, seeds=list(range(k)),
                       budget=Budget(iterations=1, episodes_per_phase=1, horizon=HORIZON))
    return cls(RandomParams(), ctx)


def run(agent, cfg, k, factory=LinearEnv, decl=DECL, **kw):
    made: list[LinearEnv] = []

    def make_env():
        made.append(factory())
        return made[-1]

    rows = list(evaluate(agent, make_env, decl, cfg, k, **kw))
    return rows, made


def test_episode_seeds_depend_only_on_seed_kind_and_point():
    cfg = EvaluationConfig(episodes=5)
    a = episode_seeds(cfg, "sweep", 3, 5)
    assert a.shape == (5,) and a.dtype == np.int64
    assert ((a >= 0) & (a < 2**31)).all()
    np.testing.assert_array_equal(a, episode_seeds(EvaluationConfig(episodes=99), "sweep", 3, 5))
    others = [episode_seeds(cfg, "sweep", 4, 5), episode_seeds(cfg, "grid", 3, 5),
              episode_seeds(EvaluationConfig(seed=7), "sweep", 3, 5)]
    assert all(not np.array_equal(a, b) for b in others)
    with pytest.raises(ValueError):
        episode_seeds(cfg, "sideways", 0, 1)


def test_episode_seeds_are_the_same_in_another_process():
    code = ("from qarl_bench.run.evaluation import episode_seeds;"
            "from qarl_bench.suite.schema import EvaluationConfig;"
            "print(episode_seeds(EvaluationConfig(), 'nominal', 0, 3).tolist())")
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=os.path.dirname(os.path.dirname(__file__)))
    here = [int(s) for s in episode_seeds(EvaluationConfig(), "nominal", 0, 3)]
    assert out.stdout.strip() == str(here)


def test_every_kind_with_hand_computed_returns():
    cfg = EvaluationConfig(episodes=2)
    k = 3
    rows, envs = run(make_agent(k, AgentWithAdversary), cfg, k)
    points = {(r.kind, r.point) for _, r in rows}
    assert len(points) == count_points(DECL, cfg) == 1 + 1 + (3 + 2) + 3 * 2
    assert len(rows) == k * len(points)
    assert sorted({i for i, _ in rows}) == list(range(k))
    by_point: dict = {}
    for i, row in rows:
        by_point.setdefault((row.kind, row.point), {})[i] = row
        assert row.episodes == 2
    for (kind, point), per_seed in by_point.items():
        seeds = episode_seeds(cfg, kind, point, 2)
        row = per_seed[0]
        # paired: every seed of the group plays the same episodes (deterministic policy here)
        assert all(per_seed[i] == row for i in range(k))
        values = {"mass": 1.0, "friction": 0.5}
        if row.parameter_1 is not None:
            values[row.parameter_1] = row.value_1
        if row.parameter_2 is not None:
            values[row.parameter_2] = row.value_2
        push = 0.5 if kind == "adversary" else 0.0  # two axes of 0.25 each
        want = [expected(int(s), values["mass"], values["friction"], push) for s in seeds]
        np.testing.assert_allclose(row.returns, want, rtol=0, atol=1e-9)
        assert row.return_mean == pytest.approx(np.mean(want))
        assert row.return_std == pytest.approx(np.std(want))
    sweeps = sorted((r.point, r.parameter_1, r.value_1) for _, r in rows if r.kind == "sweep")
    assert sorted(set(sweeps)) == [(0, "friction", 0.1), (1, "friction", 0.3),
                                   (2, "mass", 0.5), (3, "mass", 1.0), (4, "mass", 1.5)]
    grid = sorted({(r.point, r.value_1, r.value_2) for _, r in rows if r.kind == "grid"})
    assert grid == [(0, 0.5, 0.1), (1, 0.5, 0.3), (2, 1.0, 0.1), (3, 1.0, 0.3),
                    (4, 1.5, 0.1), (5, 1.5, 0.3)]
    assert all(r.parameter_1 == "mass" and r.parameter_2 == "friction"
               for _, r in rows if r.kind == "grid")
    assert len(envs) == k and all(e.closed and not e.perturbed for e in envs)
    assert all(e.restores == 5 + 6 for e in envs)


def test_no_adversary_no_adversary_rows():
    rows, _ = run(make_agent(1), EvaluationConfig(episodes=1, sweeps=False, grid=False), 1)
    assert [r.kind for _, r in rows] == ["nominal"]


def test_named_grid_and_unknown_name():
    cfg = EvaluationConfig(episodes=1, nominal=False, sweeps=False, grid=("friction", "mass"))
    rows, _ = run(make_agent(1), cfg, 1)
    assert {(r.parameter_1, r.parameter_2) for _, r in rows} == {("friction", "mass")}
    assert [r.value_1 for _, r in rows] == [0.1, 0.1, 0.1, 0.3, 0.3, 0.3]
    with pytest.raises(UserError, match="torso_mass"):
        run(make_agent(1), EvaluationConfig(grid=("torso_mass", "mass")), 1)
    with pytest.raises(ValueError):
        EvaluationConfig(grid=("mass", "mass"))


def test_environment_without_robustness_has_no_sweep_or_grid():
    decl = DECL.model_copy(update={"robustness": {}})
    cfg = EvaluationConfig(episodes=1)
    rows, _ = run(make_agent(2), cfg, 2, decl=decl)
    assert [r.kind for _, r in rows] == ["nominal", "nominal"]
    assert count_points(decl, cfg, has_adversary=False) == 1
    one = DECL.model_copy(update={"robustness": {"mass": DECL.robustness["mass"]}})
    assert [p.kind for p in plan_points(one, cfg)] == ["nominal", "adversary"] + ["sweep"] * 3


def test_restored_even_when_a_perturbed_episode_fails():
    rows = []
    made: list[LinearEnv] = []

    def make_env():
        made.append(LinearEnv(fail_when_perturbed=True))
        return made[-1]

    gen = evaluate(make_agent(2), make_env, DECL, EvaluationConfig(episodes=1), 2)
    with pytest.raises(RuntimeError, match="diverged"):
        for item in gen:
            rows.append(item)
    assert [r.kind for _, r in rows] == ["nominal", "nominal"]
    assert all(e.restores == 1 and not e.perturbed and e.closed for e in made)


def test_skipped_points_are_not_played():
    cfg = EvaluationConfig(episodes=1)
    skip = {("nominal", 0), ("sweep", 1), ("grid", 0), ("grid", 5)}
    rows, envs = run(make_agent(1), cfg, 1, skip=skip)
    done = {(r.kind, r.point) for _, r in rows}
    assert not done & skip
    assert len(done) == count_points(DECL, cfg, has_adversary=False) - len(skip)
    assert len(envs[0].resets) == len(done)


def test_best_response_trained_once_and_played():
    calls = []

    def train(agent, make_env, br_cfg):
        calls.append(br_cfg)
        assert isinstance(make_env(), LinearEnv)
        return ConstantPolicy(1.0)

    br = BestResponseConfig(steps=10)
    cfg = EvaluationConfig(episodes=2, nominal=False, sweeps=False, grid=False, best_response=br)
    rows, _ = run(make_agent(2), cfg, 2, train_best_response=train)
    assert calls == [br]
    assert [(i, r.kind) for i, r in rows] == [(0, "best_response"), (1, "best_response")]
    seeds = episode_seeds(cfg, "best_response", 0, 2)
    np.testing.assert_allclose(rows[0][1].returns, [expected(int(s), push=2.0) for s in seeds])
    assert run(make_agent(2), cfg, 2, train_best_response=train,
               skip={("best_response", 0)})[0] == []
    assert run(make_agent(2), cfg, 2)[0] == []  # no trainer given: no row, not an error
    assert len(calls) == 1
    assert env_steps(DECL, cfg, HORIZON, has_adversary=False) == 2 * HORIZON + 10
    assert env_steps(DECL, cfg, HORIZON) == 2 * 2 * HORIZON + 10


def test_config_defaults_and_forbidden_keys():
    cfg = EvaluationConfig()
    assert (cfg.episodes, cfg.deterministic, cfg.seed, cfg.curve_episodes) == (20, True, 1_000_000, 2)
    assert cfg.best_response is None
    assert EvaluationConfig(best_response={}).best_response.steps == 50_000
    assert EvaluationConfig(grid=["mass", "friction"]).grid == ("mass", "friction")
    with pytest.raises(ValueError):
        EvaluationConfig(episode=3)
    with pytest.raises(ValueError):
        EvaluationConfig(episodes=0)


def test_cartpole_swingup_real_physics():
    envs = pytest.importorskip("qarl_bench.envs")

    def make_env():
        return envs.load("cartpole-swingup", horizon=20)

    probe = make_env()
    # two values per parameter keep it short; the preset's own parameters and bodies
    robustness = {name: p.model_copy(update={"points": 2})
                  for name, p in probe.decl.robustness.items()}
    decl = probe.decl.model_copy(update={"robustness": robustness})

    class PushingAgent(RandomAgent):
        def adversary(self):
            return ConstantPolicy(1.0, dim=probe.spec.adversary_action_dim)

    ctx = AgentContext(spec=probe.spec, make_env=make_env, seeds=[0, 1],
                       budget=Budget(iterations=1, episodes_per_phase=1, horizon=20))
    agent = PushingAgent(RandomParams(), ctx)
    cfg = EvaluationConfig(episodes=2)
    rows = list(evaluate(agent, make_env, decl, cfg, 2))
    kinds = [r.kind for _, r in rows]
    assert len(rows) == 2 * count_points(decl, cfg, has_adversary=True) == 2 * (1 + 1 + 4 + 4)
    assert kinds.count("grid") == 8 and kinds.count("adversary") == 2
    for _, r in rows:
        assert len(r.returns) == 2 and all(0.0 <= x <= 20.0 for x in r.returns)  # rewards in [0, 1]
    by = {(r.kind, r.point): r.returns for i, r in rows if i == 0}
    seeds = episode_seeds(cfg, "adversary", 0, 2)[None]
    unpushed = run_episodes([make_env()], agent.protagonist(), None, seeds)[0]
    assert tuple(unpushed) != by[("adversary", 0)]  # the push changes the same episodes
    # reproducible: same seeds, deterministic policies, physics restored after every point
    assert list(evaluate(agent, make_env, decl, cfg, 2)) == rows
    assert evaluate_once_nominal(agent, make_env, decl) == by[("nominal", 0)]
    probe.close()


def evaluate_once_nominal(agent, make_env, decl):
    cfg = EvaluationConfig(episodes=2, adversary=False, sweeps=False, grid=False)
    return next(iter(evaluate(agent, make_env, decl, cfg, 1)))[1].returns


def test_an_agent_without_adversary_may_name_the_pair_of_its_adversary_point():
    class Pair(RandomAgent):
        def adversary_point(self):
            return ConstantPolicy(0.5, dim=1), ConstantPolicy(0.25)

    cfg = EvaluationConfig(episodes=2, sweeps=False, grid=False)
    rows, _ = run(make_agent(1, cls=Pair), cfg, 1)
    assert [r.kind for _, r in rows] == ["nominal", "adversary"]
    seeds = episode_seeds(cfg, "adversary", 0, 2)
    np.testing.assert_allclose(rows[1][1].returns, [expected(int(s), push=0.5) for s in seeds])
