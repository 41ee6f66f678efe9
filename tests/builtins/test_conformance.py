"""Every registered component passes the conformance checks a plugin author runs
(``qarl_bench.testing``): each algorithm trains a tiny budget on cartpole-swingup the way the worker
drives it, resumes from a checkpoint to the same numbers, is deterministic by seed and independent of
its batch mates, and declares its params and capabilities; each curriculum and metric keeps its
contract; presets of each kind (contacts and friction, early termination, gymnasium, a fixed start)
pass check_environment."""

import pytest

from qarl_bench.registry import build_registry

pytest_plugins = ["qarl_bench.testing"]

REGISTRY = build_registry()
ALGORITHMS = REGISTRY.names("algorithm")


@pytest.mark.parametrize("name", ALGORITHMS)
def test_algorithm_conforms(name):
    from qarl_bench.testing import check_algorithm, tiny_params

    component = REGISTRY.get("algorithm", name)
    params = None
    if "attack_steps" in component.params.model_fields:  # keep CAT's attack short
        params = tiny_params(component, attack_steps=5)
    check_algorithm(component, params, registry=REGISTRY)


@pytest.mark.parametrize("name", REGISTRY.names("curriculum"))
def test_curriculum_conforms(name):
    from qarl_bench.testing import check_curriculum

    check_curriculum(REGISTRY.get("curriculum", name))


@pytest.mark.parametrize("name", REGISTRY.names("metric"))
def test_metric_conforms(name):
    from qarl_bench.testing import check_metric

    check_metric(REGISTRY.get("metric", name))


@pytest.mark.parametrize(("name", "random_starts"), [
    ("cheetah-run", True), ("gym-hopper-torso", True),
    ("quadruped-walk", False),  # starts at the model's initial pose by design (presets.QUADRUPED_START)
])
def test_environment_conforms(name, random_starts):
    from qarl_bench.testing import check_environment

    check_environment(REGISTRY.get("environment", name), random_starts=random_starts)


def test_the_baselines_are_registered():
    assert {"force-curriculum", "mixedne-ld", "cat"} <= set(ALGORITHMS)


def test_the_fixtures_build_a_real_task_and_a_context(qarl_env, qarl_context, qarl_registry):
    from qarl_bench.builtins import sac

    assert qarl_env.reset(0).shape == (qarl_env.spec.obs_dim,)
    ctx = qarl_context(seeds=[3])
    assert ctx.seeds == [3] and set(ctx.robustness) == {"pole_mass", "cart_mass"}
    assert ctx.environment.id == "cartpole-swingup"
    registry = qarl_registry(sac)
    assert registry.names("algorithm") == ["sac"] and registry.names("environment") == []
