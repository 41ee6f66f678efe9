"""Perturbations set what they declare, and restore() leaves no trace, bit for bit."""

import numpy as np
import pytest

from qarl_bench import envs


def trajectory(env, seed=5, steps=40):
    rng = np.random.default_rng(seed)
    out = [env.reset(seed)]
    for _ in range(steps):
        obs, reward, *_ = env.step(rng.uniform(-1, 1, env.spec.protagonist_action_dim),
                                   rng.uniform(-1, 1, env.spec.adversary_action_dim))
        out += [obs, np.array([reward])]
    return np.concatenate(out)


ROBUSTNESS = {
    "torso_mass": {"kind": "mass", "body": "torso", "inertia": False, "range": [3, 9]},
    "torso_mass_authors": {"kind": "mass", "body": "torso", "inertia": False, "range": [3, 9],
                           "recompute_constants": False},
    "torso_mass_inertia": {"kind": "mass", "body": "torso", "inertia": True, "mode": "scale",
                           "range": [0.5, 1.5]},
    "feet_mass": {"kind": "mass", "bodies": ["bfoot", "ffoot"], "inertia": False,
                  "range": [2, 3]},
    "friction": {"kind": "friction", "range": [0.1, 1.9]},
    "foot_friction": {"kind": "friction", "geoms": ["bfoot"], "mode": "scale", "range": [0.5, 2]},
    "damping": {"kind": "field", "field": "dof_damping", "body": "bthigh", "mode": "scale",
                "range": [0, 2]},
    "gravity": {"kind": "field", "field": "opt.gravity", "mode": "scale", "range": [0.5, 1.5]},
    "timestep": {"kind": "field", "field": "opt.timestep", "range": [0.005, 0.02]},
}


@pytest.fixture(scope="module")
def cheetah():
    return envs.load("cheetah-run", horizon=100, robustness=ROBUSTNESS)


@pytest.fixture(autouse=True)
def _restored(cheetah):
    yield
    cheetah.restore()


def test_perturb_sets_the_declared_values(cheetah):
    m = cheetah.model
    names = ["world"] + cheetah.body_names()
    torso = names.index("torso")
    mass0, inertia0 = m.body_mass[torso], m.body_inertia[torso].copy()
    cheetah.perturb({"torso_mass": 9.0})
    assert m.body_mass[torso] == 9.0
    np.testing.assert_array_equal(m.body_inertia[torso], inertia0)  # inertia: False
    cheetah.restore()
    cheetah.perturb({"torso_mass_inertia": 1.5})
    assert m.body_mass[torso] == mass0 * 1.5
    np.testing.assert_allclose(m.body_inertia[torso], inertia0 * 1.5)
    cheetah.restore()
    cheetah.perturb({"friction": 0.1, "feet_mass": 2.5})
    assert (m.geom_friction[:, 0] == 0.1).all()
    assert m.body_mass[names.index("bfoot")] == m.body_mass[names.index("ffoot")] == 2.5
    cheetah.restore()
    friction0 = m.geom_friction.copy()
    cheetah.perturb({"foot_friction": 2.0})
    changed = np.flatnonzero(m.geom_friction[:, 0] != friction0[:, 0])
    assert len(changed) == 1 and m.geom_friction[changed[0], 0] == 2 * friction0[changed[0], 0]
    cheetah.restore()
    cheetah.perturb({"gravity": 0.5, "timestep": 0.02})
    assert m.opt.gravity[2] == pytest.approx(-4.905) and m.opt.timestep == 0.02
    cheetah.restore()
    assert m.opt.gravity[2] == pytest.approx(-9.81) and m.opt.timestep == 0.01


def test_mass_change_changes_the_trajectory_and_restore_undoes_it_exactly(cheetah):
    nominal = trajectory(cheetah)
    saved = {f: getattr(cheetah.model, f).copy() for f in
             ("body_mass", "body_inertia", "body_subtreemass", "dof_invweight0", "geom_friction",
              "dof_damping", "actuator_acc0")}
    for name, decl in ROBUSTNESS.items():
        value = decl["range"][1]
        cheetah.perturb({name: value})
        assert not np.array_equal(trajectory(cheetah), nominal), name
        cheetah.restore()
        np.testing.assert_array_equal(trajectory(cheetah), nominal)
    for field, value in saved.items():
        np.testing.assert_array_equal(getattr(cheetah.model, field), value)


def test_mass_perturbation_updates_the_derived_constants(cheetah):
    subtree0 = cheetah.model.body_subtreemass[0]
    cheetah.perturb({"torso_mass": 9.0})
    assert cheetah.model.body_subtreemass[0] == pytest.approx(subtree0 + 9.0 - 6.2502, abs=1e-3)
    cheetah.restore()
    assert cheetah.model.body_subtreemass[0] == subtree0


def test_without_recomputed_constants_only_the_mass_changes(cheetah):
    """The QARL authors' perturbation: body_mass alone, the subtree masses stay nominal, so the
    subtreelinvel sensor the speed rewards read overstates a heavier torso's speed."""
    m = cheetah.model
    subtree0, invweight0 = m.body_subtreemass.copy(), m.dof_invweight0.copy()
    nominal = trajectory(cheetah)
    cheetah.perturb({"torso_mass_authors": 9.0})
    assert m.body_mass[1] == 9.0
    np.testing.assert_array_equal(m.body_subtreemass, subtree0)
    np.testing.assert_array_equal(m.dof_invweight0, invweight0)
    assert not np.array_equal(trajectory(cheetah), nominal)  # the dynamics do use the new mass
    cheetah.restore()
    np.testing.assert_array_equal(trajectory(cheetah), nominal)


def test_an_added_option_at_its_default_stays_out_of_the_dump():
    """Trial ids hash the dumped declaration: an option added later must not change them."""
    from qarl_bench.api import PerturbationDecl

    plain = PerturbationDecl.model_validate(ROBUSTNESS["torso_mass"])
    assert "recompute_constants" not in plain.model_dump(mode="json")
    authors = PerturbationDecl.model_validate(ROBUSTNESS["torso_mass_authors"])
    assert authors.model_dump(mode="json")["recompute_constants"] is False
    assert PerturbationDecl.model_validate(authors.model_dump(mode="json")) == authors


def test_reset_alone_does_not_restore_so_restore_must(cheetah):
    cheetah.perturb({"torso_mass": 3.0})
    cheetah.reset(0)
    assert cheetah.model.body_mass[1] == 3.0
    cheetah.restore()


def test_gymnasium_scale_perturbations_restore():
    env = envs.load("gym-hopper-torso", horizon=30)
    nominal = trajectory(env, steps=20)
    mass0 = env.model.body_mass[1]
    env.perturb({"torso_mass": 1.5, "friction": 0.5})
    assert env.model.body_mass[1] == mass0 * 1.5
    assert not np.array_equal(trajectory(env, steps=20), nominal)
    env.restore()
    np.testing.assert_array_equal(trajectory(env, steps=20), nominal)


def test_unknown_parameter_is_refused(cheetah):
    with pytest.raises(KeyError, match="torso_mass"):
        cheetah.perturb({"torso_mas": 1.0})
