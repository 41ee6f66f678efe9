"""Gear, damping, gravity and the evaluation noises: they set what they declare, sweeps play them, and
restore() leaves the MuJoCo model bit for bit as loaded and the noise off."""

import numpy as np
import pytest

from qarl_bench import envs
from qarl_bench.run.evaluation import episode_seeds, evaluate
from qarl_bench.run.rollout import run_episodes
from qarl_bench.suite.schema import EvaluationConfig

DYNAMICS = {
    "gear": {"kind": "gear", "mode": "scale", "range": [0.5, 1.5]},
    "thigh_gear": {"kind": "gear", "actuators": ["bthigh", "fthigh"], "range": [40, 200]},
    "damping": {"kind": "damping", "mode": "scale", "range": [0, 3]},
    "thigh_damping": {"kind": "damping", "joints": ["bthigh"], "range": [0, 20]},
    "gravity": {"kind": "gravity", "range": [3, 20]},
    "gravity_scale": {"kind": "gravity", "mode": "scale", "range": [0.5, 1.5]},
    "obs_noise": {"kind": "observation_noise", "range": [0, 0.2], "points": 3},
    "act_noise": {"kind": "action_noise", "range": [0, 0.5], "points": 3},
}


class Linear:
    """A fixed deterministic policy that reads every observation dimension (so noise matters)."""

    def __init__(self, obs_dim: int, act_dim: int):
        self.w = np.random.default_rng(0).uniform(-1, 1, (obs_dim, act_dim))

    def act(self, obs, deterministic=True):
        return np.stack([np.tanh(o @ self.w) for o in obs])  # row by row: batch-size free rounding


class FixedAgent:
    def __init__(self, policy):
        self.policy = policy

    def protagonist(self):
        return self.policy

    def adversary_point(self):  # Agent's default: no adversary point without a trained adversary
        return None

    def adversary(self):
        return None


def model_arrays(model):
    """Every array of the model and of its options, copied."""
    out = {}
    for owner, prefix in ((model, ""), (model.opt, "opt.")):
        for name in dir(owner):
            if name.startswith("_"):
                continue
            try:
                value = getattr(owner, name)
            except Exception:  # noqa: BLE001 - attributes of absent features raise
                continue
            if isinstance(value, np.ndarray):
                out[prefix + name] = value.copy()
            elif isinstance(value, int | float):
                out[prefix + name] = value
    return out


def assert_model_is(model, saved):
    now = model_arrays(model)
    assert now.keys() == saved.keys()
    for name, value in saved.items():
        np.testing.assert_array_equal(now[name], value, err_msg=name)


def trajectory(env, seed=5, steps=30):
    rng = np.random.default_rng(seed)
    out = [env.reset(seed)]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, env.spec.protagonist_action_dim),
                                   rng.uniform(-1, 1, env.spec.adversary_action_dim))
        out += [obs, np.array([reward])]
    return np.concatenate(out)


@pytest.fixture(scope="module")
def cheetah():
    return envs.load("cheetah-run", horizon=100, robustness=DYNAMICS)


@pytest.fixture(autouse=True)
def _restored(cheetah):
    yield
    cheetah.restore()


def test_each_sets_its_declared_values(cheetah):
    m = cheetah.model
    gear0, damping0, gravity0 = m.actuator_gear.copy(), m.dof_damping.copy(), m.opt.gravity.copy()
    cheetah.perturb({"gear": 1.5})
    np.testing.assert_array_equal(m.actuator_gear[:, 0], gear0[:, 0] * 1.5)
    np.testing.assert_array_equal(m.actuator_gear[:, 1:], gear0[:, 1:])
    cheetah.restore()
    cheetah.perturb({"thigh_gear": 200.0, "thigh_damping": 20.0})
    thighs = [m.actuator("bthigh").id, m.actuator("fthigh").id]
    assert (m.actuator_gear[thighs, 0] == 200).all()
    assert np.count_nonzero(m.actuator_gear[:, 0] != gear0[:, 0]) == 2
    dof = m.jnt_dofadr[m.joint("bthigh").id]
    assert m.dof_damping[dof] == 20 and np.count_nonzero(m.dof_damping != damping0) == 1
    cheetah.restore()
    cheetah.perturb({"damping": 3.0})
    np.testing.assert_array_equal(m.dof_damping, damping0 * 3)
    cheetah.restore()
    cheetah.perturb({"gravity": 20.0})
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -20.0])
    cheetah.restore()
    cheetah.perturb({"gravity_scale": 0.5})
    np.testing.assert_array_equal(m.opt.gravity, gravity0 * 0.5)


def test_each_changes_the_dynamics_and_restore_undoes_it_bit_for_bit(cheetah):
    """dm_control's reset() keeps changed model values: restore() must put every array back."""
    saved = model_arrays(cheetah.model)
    nominal = trajectory(cheetah)
    for name, decl in DYNAMICS.items():
        cheetah.perturb({name: decl["range"][1]})
        cheetah.reset(0)
        assert not np.array_equal(trajectory(cheetah), nominal), name
        cheetah.restore()
        assert_model_is(cheetah.model, saved)
        np.testing.assert_array_equal(trajectory(cheetah), nominal)
    cheetah.perturb({name: decl["range"][1] for name, decl in DYNAMICS.items()
                     if name not in ("gear", "damping", "gravity_scale")})
    cheetah.restore()
    assert_model_is(cheetah.model, saved)
    np.testing.assert_array_equal(trajectory(cheetah), nominal)


def test_sigma_zero_is_exactly_nominal_and_draws_nothing(cheetah):
    nominal = trajectory(cheetah)
    cheetah.perturb({"obs_noise": 0.0, "act_noise": 0.0})
    np.testing.assert_array_equal(trajectory(cheetah), nominal)


def test_noise_is_seeded_by_the_episode_and_each_kind_has_its_own_stream(cheetah):
    clean = cheetah.reset(7)
    cheetah.perturb({"obs_noise": 0.1})
    noisy = cheetah.reset(7)
    assert not np.array_equal(noisy, clean)
    assert np.std(noisy - clean) == pytest.approx(0.1, rel=0.6)
    np.testing.assert_array_equal(cheetah.reset(7), noisy)  # the same seed, the same noise
    assert not np.array_equal(cheetah.reset(8), noisy)
    first = trajectory(cheetah)
    cheetah.perturb({"act_noise": 0.3})  # the observation stream does not move
    np.testing.assert_array_equal(cheetah.reset(7), noisy)
    assert not np.array_equal(trajectory(cheetah), first)


def test_action_noise_stays_in_the_action_space(cheetah):
    cheetah.perturb({"act_noise": 0.5})
    cheetah.reset(1)
    executed = np.stack([cheetah.perturbations.act(np.full(6, 0.9)) for _ in range(200)])
    assert executed.max() == 1.0 and executed.min() >= -1.0
    assert 0.9 - 0.2 < executed.mean() < 0.9  # clipping pulls the mean below the intended action
    cheetah.restore()
    np.testing.assert_array_equal(cheetah.perturbations.act(np.full(6, 0.9)), np.full(6, 0.9))


def test_sweeps_play_them_batch_independently_and_sigma_zero_matches_nominal():
    robustness = {
        "obs_noise": {"kind": "observation_noise", "range": [0, 0.2], "points": 2},
        "act_noise": {"kind": "action_noise", "range": [0, 0.3], "points": 2},
        "gear": {"kind": "gear", "mode": "scale", "range": [1, 1.5], "points": 2},
    }

    def make_env():
        return envs.load("cheetah-run", horizon=25, robustness=robustness)

    probe = make_env()
    decl = probe.decl
    agent = FixedAgent(Linear(probe.spec.obs_dim, probe.spec.protagonist_action_dim))
    probe.close()
    cfg = EvaluationConfig(episodes=2, adversary=False, grid=["gear", "obs_noise"], seed=3)

    def rows(k):
        out = [[] for _ in range(k)]
        for i, row in evaluate(agent, make_env, decl, cfg, k):
            out[i].append(row)
        return out

    one, = rows(1)
    pair = rows(2)
    assert pair[0] == pair[1] == one  # no seed's noise depends on its batch mates
    assert {(r.kind, r.parameter_1) for r in one} >= {("sweep", "obs_noise"), ("sweep", "act_noise"),
                                                      ("sweep", "gear"), ("grid", "gear")}
    plain = make_env()
    for row in one:  # replayed unperturbed with the point's own seeds
        seeds = episode_seeds(cfg, row.kind, row.point, cfg.episodes)[None]
        replay = tuple(run_episodes([plain], agent.policy, None, seeds)[0])
        neutral = {"obs_noise": 0.0, "act_noise": 0.0, "gear": 1.0}
        values = [(row.parameter_1, row.value_1), (row.parameter_2, row.value_2)]
        at_nominal = all(name is None or neutral[name] == value for name, value in values)
        assert (replay == row.returns) == at_nominal, row
    assert plain.perturbations.dirty is False
    plain.close()


def test_gymnasium_dynamics_restore_exactly():
    env = envs.load("gym-hopper-torso", horizon=30, robustness={
        "gear": {"kind": "gear", "actuators": [0], "mode": "scale", "range": [0.5, 2]},
        "damping": {"kind": "damping", "joints": ["foot_joint"], "range": [0, 5]},
        "gravity": {"kind": "gravity", "mode": "scale", "range": [0.5, 1.5]},
        "obs_noise": {"kind": "observation_noise", "range": [0, 0.05]},
    })
    saved = model_arrays(env.model)
    nominal = trajectory(env, steps=20)
    gear0 = env.model.actuator_gear[:, 0].copy()
    with pytest.raises(Exception, match=r"unknown actuator 3; valid actuators: none \(by index, 0..2"):
        envs.load("gym-hopper-torso", robustness={"gear": {"kind": "gear", "actuators": [3],
                                                           "range": [1, 2]}})
    env.perturb({"gear": 2.0, "damping": 5.0, "gravity": 1.5, "obs_noise": 0.05})
    assert env.model.actuator_gear[0, 0] == 2 * gear0[0]
    assert not np.array_equal(trajectory(env, steps=20), nominal)
    env.restore()
    assert_model_is(env.model, saved)
    np.testing.assert_array_equal(trajectory(env, steps=20), nominal)
    env.close()


def test_batched_rollout_noise_independent_of_batch_mates():
    made = [envs.load("cartpole-swingup", horizon=20, robustness={
        "obs_noise": {"kind": "observation_noise", "range": [0, 0.1]}}) for _ in range(3)]
    policy = Linear(made[0].spec.obs_dim, made[0].spec.protagonist_action_dim)
    for env in made:
        env.perturb({"obs_noise": 0.1})
    together = run_episodes(made, policy, None, np.array([[11, 12], [13, 14], [11, 12]]))
    alone = run_episodes(made[1:2], policy, None, np.array([[13, 14]]))
    np.testing.assert_array_equal(together[1], alone[0])
    np.testing.assert_array_equal(together[0], together[2])


def test_figures_know_their_units_and_nominal_values():
    from qarl_bench.builtins import adversaries, environments
    from qarl_bench.report.nominal import axis_label, nominal_values
    from qarl_bench.testing import registry_of

    env = envs.load("cheetah-run", robustness=DYNAMICS)
    config = {"environment": env.decl.model_dump(mode="json")}
    env.close()
    nominal = nominal_values(config, registry_of(adversaries, environments))
    assert nominal["gravity"] == pytest.approx(9.81) and nominal["gravity_scale"] == 1.0
    assert nominal["thigh_gear"] is None  # bthigh 120, fthigh 90: no one nominal value to mark
    assert nominal["thigh_damping"] == 6.0 and nominal["obs_noise"] == nominal["act_noise"] == 0.0
    assert axis_label(config, "gravity") == "gravity (m/s^2)"
    assert axis_label(config, "obs_noise") == "obs_noise (sigma)"
    assert axis_label(config, "gear") == "gear (x nominal)"


def test_names_are_names_or_indices_not_booleans():
    from pydantic import ValidationError

    from qarl_bench.api import PerturbationDecl

    with pytest.raises(ValidationError, match="not true/false") as info:
        PerturbationDecl.model_validate({"kind": "gear", "actuators": [True], "range": [1, 2]})
    assert info.value.errors()[0]["loc"] == ("actuators",)
    plain = PerturbationDecl.model_validate({"kind": "gear", "range": [1, 2]})
    assert "actuators" not in plain.model_dump(mode="json")  # trial ids of older kinds stay put
