"""Every registered environment component loads, validates clean and steps; the paper's rows exist."""

import numpy as np
import pytest

from qarl_bench import envs
from qarl_bench.api import EnvironmentDecl
from qarl_bench.builtins import environments as plugin
from qarl_bench.envs.components import environment_components
from qarl_bench.registry import Registry

PRESETS = [c for c in environment_components() if c.name not in ("dm_control", "gymnasium")]
PAPER_ROWS = [
    "cheetah-run", "walker-walk", "walker-run", "walker-stand", "hopper-hop", "hopper-stand",
    "cartpole-balance", "cartpole-balance_sparse", "cartpole-swingup", "cartpole-swingup_sparse",
    "pendulum-swingup", "acrobot-swingup", "acrobot-swingup_sparse", "reacher-easy", "reacher-hard",
    "ball_in_cup-catch", "quadruped-walk", "quadruped-run", "quadruped-reach-goal",
    "quadruped-navigation-wind",
]
RARL = ["gym-halfcheetah-torso", "gym-halfcheetah-feet", "gym-halfcheetah-torso-feet",
        "gym-hopper-torso", "gym-hopper-foot", "gym-walker2d-torso", "gym-walker2d-feet",
        "gym-invertedpendulum-pole", "gym-swimmer-torso"]


def test_plugin_registers_backends_and_every_preset():
    registry = Registry()
    plugin.register_environments(registry.registrar("tests"))
    names = registry.names("environment")
    assert set(PAPER_ROWS + RARL + ["dm_control", "gymnasium"]) <= set(names)
    for name in names:
        component = registry.get("environment", name)
        assert component.description and "\n" not in component.description
        assert component.tags and component.validate is not None


@pytest.mark.parametrize("component", PRESETS, ids=lambda c: c.name)
def test_preset_validates_loads_and_steps(component):
    decl = EnvironmentDecl.model_validate({"id": component.name, **component.defaults})
    assert component.validate(decl) == []
    env = component.build(decl, 4)
    spec = env.spec
    assert decl.adversary is not None and spec.adversary_action_dim >= 1
    assert len(spec.adversary_axes) == spec.adversary_action_dim
    rng = np.random.default_rng(0)
    obs = env.reset(0)
    assert obs.shape == (spec.obs_dim,) and obs.dtype == np.float64
    for t in range(4):
        obs, reward, terminated, truncated = env.step(
            rng.uniform(-1, 1, spec.protagonist_action_dim),
            rng.uniform(-1, 1, spec.adversary_action_dim))
        assert obs.shape == (spec.obs_dim,) and np.isfinite(obs).all() and np.isfinite(reward)
        if terminated:
            break
        assert truncated == (t == 3)
    first = {name: p.values()[0] for name, p in decl.robustness.items()}
    env.perturb(first)
    env.reset(1)
    env.step(np.zeros(spec.protagonist_action_dim), None)
    env.restore()
    env.close()


def test_paper_nominal_values_are_the_models():
    env = envs.load("cheetah-run")
    assert env.model.body_mass[1] == pytest.approx(6.25, abs=1e-3)
    env = envs.load("pendulum-swingup")  # the paper's variant: 0.1 kg pole, 1 kg end mass
    names = ["world"] + env.body_names()
    assert env.model.body_mass[names.index("pole")] == pytest.approx(0.1)
    assert env.model.body_mass[names.index("mass")] == pytest.approx(1.0)


def test_robustness_ranges_are_inclusive():
    decl = EnvironmentDecl.model_validate({"id": "c", **envs.all_components()["cheetah-run"].defaults})
    values = decl.robustness["torso_mass"].values()
    assert len(values) == 11 and values[0] == 3.0 and values[-1] == 9.0


def test_load_accepts_backend_prefixes_and_rejects_unknown_names():
    assert envs.load("dm_control:cartpole/swingup").spec.adversary_action_dim == 0
    assert envs.load("gymnasium:InvertedPendulum-v5").spec.protagonist_action_dim == 1
    from qarl_bench.errors import UserError

    with pytest.raises(UserError, match="did you mean 'cheetah-run'"):
        envs.load("cheetah-runn")
    with pytest.raises(UserError, match="torsoo"):
        envs.load("cheetah-run", adversary={"bodies": {"torsoo": ["x"]}})
