"""The adversary kinds' effect on one control step, against their documented formulas (exact)."""

import numpy as np
import pytest

from qarl_bench.api import EnvironmentDecl
from qarl_bench.registry import build_registry
from qarl_bench.run.evaluation import SEED_STREAMS, UniformAdversaryEnv
from qarl_bench.run.rollout import run_episodes

STEPS = 60


@pytest.fixture(scope="module")
def registry():
    return build_registry()


def make(registry, preset: str, adversary, horizon: int = STEPS):
    component = registry.get("environment", preset)
    data = {**dict(component.defaults), "id": preset}
    data.setdefault("component", preset)
    if adversary != "preset":
        data["adversary"] = adversary
    return component.build(EnvironmentDecl.model_validate(data), horizon)


def trajectory(env, protagonist: np.ndarray, adversary: np.ndarray | None, seed: int = 5):
    """Observations and rewards of one episode under fixed action sequences."""
    out = [env.reset(seed)]
    for t in range(len(protagonist)):
        obs, reward, _, _ = env.step(protagonist[t], None if adversary is None else adversary[t])
        out += [np.asarray(obs).copy(), np.array([reward])]
    return np.concatenate([np.ravel(x) for x in out])


def actions(env, seed: int):
    rng = np.random.default_rng(seed)
    spec = env.spec
    return (rng.uniform(-1, 1, (STEPS, spec.protagonist_action_dim)),
            rng.uniform(-1.5, 1.5, (STEPS, max(spec.adversary_action_dim, 1))))


@pytest.mark.parametrize("adversary", [
    {"kind": "action", "mode": "noisy", "alpha": 0.0},
    {"kind": "action", "mode": "probabilistic", "alpha": 0.0},
    {"kind": "observation", "bound": 0.0},
    {"kind": "observation", "bound": 0.0, "scale": "std", "dims": [0, 3]},
], ids=["nr-alpha0", "pr-alpha0", "obs-bound0", "obs-std-bound0"])
def test_a_zero_threat_is_exactly_no_adversary(registry, adversary):
    threat = make(registry, "cheetah-run", adversary)
    plain = make(registry, "cheetah-run", None)
    a_p, a_adv = actions(threat, 1)
    assert threat.spec.adversary_kind == adversary["kind"]
    assert np.array_equal(trajectory(threat, a_p, a_adv), trajectory(plain, a_p, None))


def test_pr_mdp_alpha_one_executes_the_adversary_every_step(registry):
    threat = make(registry, "walker-walk", {"kind": "action", "mode": "probabilistic", "alpha": 1.0})
    plain = make(registry, "walker-walk", None)
    assert threat.spec.adversary_action_dim == threat.spec.protagonist_action_dim
    a_p, _ = actions(threat, 2)
    a_adv = np.random.default_rng(3).uniform(-1, 1, a_p.shape)
    replaced = []
    threat.reset(5)
    for t in range(STEPS):
        threat.step(a_p[t], a_adv[t])
        replaced.append(threat.threat.replaced)
    assert all(replaced)
    assert np.array_equal(trajectory(threat, a_p, a_adv), trajectory(plain, a_adv, None))
    assert not np.array_equal(trajectory(plain, a_adv, None), trajectory(plain, a_p, None))


def test_nr_mdp_executes_the_mixture(registry):
    alpha = 0.3
    threat = make(registry, "walker-walk", {"kind": "action", "mode": "noisy", "alpha": alpha})
    plain = make(registry, "walker-walk", None)
    a_p, _ = actions(threat, 4)
    a_adv = np.random.default_rng(5).uniform(-1, 1, a_p.shape)
    mixed = (1 - alpha) * a_p + alpha * a_adv
    assert np.array_equal(trajectory(threat, a_p, a_adv), trajectory(plain, mixed, None))


def test_pr_mdp_replaces_with_probability_alpha_from_the_episode_seed(registry):
    env = make(registry, "walker-walk", {"kind": "action", "mode": "probabilistic", "alpha": 0.25},
               horizon=400)
    a_p = np.zeros(env.spec.protagonist_action_dim)

    def coins(seed):
        env.reset(seed)
        out = []
        for _ in range(400):
            env.step(a_p, np.ones_like(a_p))
            out.append(env.threat.replaced)
        return np.array(out)

    first = coins(11)
    assert np.array_equal(first, coins(11))  # the episode seed fixes the coin
    assert 0.18 < first.mean() < 0.32


@pytest.mark.parametrize("scale", ["absolute", "std"])
def test_the_observation_perturbation_never_exceeds_its_bound(registry, scale):
    bound, dims = 0.2, [0, 2, 5, 16]
    env = make(registry, "cheetah-run", {"kind": "observation", "bound": bound, "dims": dims,
                                         "scale": scale})
    threat = env.threat
    assert env.spec.adversary_action_dim == len(dims)
    per_dim = bound * (threat.std[dims] if scale == "std" else np.ones(len(dims)))
    if scale == "std":
        assert np.all(threat.std > 0) and threat.std.shape == (env.spec.obs_dim,)
    assert np.allclose(env.spec.adversary_bounds, per_dim)
    a_p, a_adv = actions(env, 6)  # adversary actions up to 1.5: clipped to the bound
    env.reset(5)
    others = np.setdiff1d(np.arange(env.spec.obs_dim), dims)
    largest = np.zeros(len(dims))
    for t in range(STEPS):
        seen, _, _, _ = env.step(a_p[t], a_adv[t])
        delta = seen - threat.last_true
        assert np.all(np.abs(delta[dims]) <= per_dim * (1 + 1e-12))
        assert np.all(delta[others] == 0.0)
        largest = np.maximum(largest, np.abs(delta[dims]))
    assert np.allclose(largest, per_dim)  # actions beyond 1 reach the bound, not past it


def test_the_random_threat_is_uniform_at_the_bound_and_seeded_per_episode(registry):
    env = UniformAdversaryEnv(make(registry, "cheetah-run",
                                   {"kind": "action", "mode": "noisy", "alpha": 0.0}))

    class Still:
        def act(self, obs, deterministic):
            return np.zeros((len(obs), 6))

    one = run_episodes([env], Still(), None, np.array([[3, 4]]))
    again = run_episodes([env], Still(), None, np.array([[4, 3]]))
    assert np.array_equal(one[0], again[0][::-1])  # each episode's draws follow its own seed


def test_episode_seed_streams_are_fixed_numbers():
    # Today's positions in KINDS (and "curve" after them): stored episodes keep their seeds.
    assert {k: SEED_STREAMS[k] for k in ("nominal", "adversary", "sweep", "grid", "best_response",
                                         "curve")} == {"nominal": 0, "adversary": 1, "sweep": 2,
                                                       "grid": 3, "best_response": 4, "curve": 5}
    assert SEED_STREAMS["threat_random"] == 16 and SEED_STREAMS["threat_best_response"] == 17
    assert len(set(SEED_STREAMS.values())) == len(SEED_STREAMS)


def test_the_documented_plugin_kind_validates_builds_and_steps(tmp_path, monkeypatch, capsys):
    import re
    from pathlib import Path

    from qarl_bench.cli import main
    from qarl_bench.registry import build_registry
    from qarl_bench.suite.resolve import resolve_file

    doc = (Path(__file__).parents[2] / "docs" / "threat-models.md").read_text()
    (code,) = [c for c in re.findall(r"```python\n(.*?)```", doc, re.S) if "register_adversary_kinds" in c]
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "delay_kind.py").write_text(code)
    monkeypatch.setenv("QARL_BENCH_PLUGINS", str(folder))
    suite = tmp_path / "s.yaml"
    suite.write_text("name: s\nenvironments:\n  - {preset: cartpole-swingup, id: cp, "
                     "adversary: {kind: delay, bound: 0.3}}\nalgorithms: [rarl]\n")
    (trial, *_) = resolve_file(suite).trials
    registry = build_registry()
    env = registry.get("environment", trial.environment.component).build(trial.environment, 20)
    assert env.spec.adversary_kind == "delay" and env.spec.adversary_bounds == (0.3,)
    env.reset(1)
    env.step(np.ones(1), np.ones(1))
    assert np.array_equal(env.threat.last, np.ones(1))
    suite.write_text("name: s\nenvironments:\n  - {preset: cartpole-swingup, id: cp, "
                     "adversary: {kind: delay, bound: fast}}\nalgorithms: [rarl]\n")
    assert main(["validate", str(suite)]) == 2
    err = capsys.readouterr().err
    assert f"{suite}:3:" in err and "bound" in err and len(err.strip().splitlines()) == 1
    suite.write_text("name: s\nenvironments:\n  - {preset: cartpole-swingup, id: cp, "
                     "adversary: {kind: dealy}}\nalgorithms: [rarl]\n")
    assert main(["validate", str(suite)]) == 2
    assert "did you mean 'delay'" in capsys.readouterr().err
