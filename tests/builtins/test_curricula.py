import numpy as np
import pytest

from qarl_bench.api import CurriculumContext
from qarl_bench.builtins.curricula import (
    LinearParams,
    LinearSchedule,
    PointParams,
    PointTeacher,
    ReducedSamplingGamma,
    SelfPacedGamma,
    SelfPacedGammaParams,
)
from qarl_bench.registry import build_registry

CTX = CurriculumContext(iterations=30, episodes_per_phase=5, gamma=0.99, horizon=500)


def _run(teacher, returns_of, updates, seed=0):
    """Feed ``updates`` batches of M pairs; returns the shapes after each update."""
    rng = np.random.default_rng(seed)
    shapes = []
    for _ in range(updates):
        values = teacher.sample(teacher.params.buffer_size, rng)
        teacher.observe(values, returns_of(values))
        shapes.append(teacher.shape)
    return shapes


def test_all_curricula_are_registered_with_described_params():
    registry = build_registry()
    for name in ("self-paced-gamma", "reduced-sampling", "linear", "point"):
        component = registry.get("curriculum", name)
        assert component.description
        assert all(f.description for f in component.params.model_fields.values())
        curriculum = component.build(component.params(), CTX)
        assert curriculum.sample(5, np.random.default_rng(0)).shape == (5,)
        assert curriculum.mean() == pytest.approx(0.05)
        assert "mean" in curriculum.log_state()


def test_paper_defaults():
    p = SelfPacedGammaParams()
    assert (p.initial_shape, p.target_shape, p.rate, p.epsilon, p.xi, p.buffer_size) == (
        50, 1, 1000, 0.5, 10, 30)


def test_every_step_stays_inside_the_trust_region_and_reaches_the_target_in_about_13():
    teacher = SelfPacedGamma(SelfPacedGammaParams())
    previous = teacher.shape
    steps = 0
    while not teacher.target_reached and steps < 40:
        _run(teacher, lambda v: np.full(len(v), 50.0), 1, seed=steps)
        assert teacher.shape < previous  # moves toward the target every time
        assert teacher.kl(teacher.shape, previous) <= 0.5 + 1e-3
        previous = teacher.shape
        steps += 1
    assert teacher.target_reached and teacher.shape == 1.0
    assert 10 <= steps <= 16 and teacher.accepted == steps
    assert teacher.mean() == pytest.approx(0.001)
    # at the target it stays there
    _run(teacher, lambda v: np.full(len(v), 50.0), 2)
    assert teacher.shape == 1.0 and teacher.accepted == steps



def test_after_target_continue_keeps_updating_from_where_it_reached_the_target():
    teacher = SelfPacedGamma(SelfPacedGammaParams(after_target="continue"))
    steps = 0
    while not teacher.target_reached and steps < 40:
        _run(teacher, lambda v: np.full(len(v), 50.0), 1, seed=steps)
        steps += 1
    assert teacher.target_reached and teacher.shape != 1.0  # no snap: where its last step ended
    reached, accepted = teacher.shape, teacher.accepted
    _run(teacher, lambda v: np.full(len(v), 50.0), 2, seed=99)
    assert teacher.accepted > accepted  # it goes on stepping toward the target
    assert abs(teacher.shape - 1.0) <= abs(reached - 1.0)
    assert "after_target" not in SelfPacedGammaParams().model_dump()  # ids stay at the default

def test_returns_below_xi_do_not_move_it():
    teacher = SelfPacedGamma(SelfPacedGammaParams())
    shapes = _run(teacher, lambda v: np.full(len(v), 9.9), 3)
    assert shapes == [50.0] * 3 and teacher.accepted == 0 and teacher.updates == 3
    assert teacher.log_state()["below_xi"] == 3 and teacher.log_state()["rejected"] == 0


def test_it_updates_once_every_m_pairs_and_clears_its_buffer():
    teacher = SelfPacedGamma(SelfPacedGammaParams())
    rng = np.random.default_rng(0)
    for _ in range(2):
        teacher.observe(teacher.sample(10, rng), np.full(10, 50.0))
    assert teacher.shape == 50.0 and teacher.updates == 0
    teacher.observe(teacher.sample(10, rng), np.full(10, 50.0))
    assert teacher.shape < 50.0 and teacher.updates == 1
    assert teacher.state_dict()["values"] == []


def test_the_performance_constraint_stops_it_where_the_estimate_meets_xi():
    # J(alpha) = 1000 alpha: the threshold xi = 10 is met while the mean stays above ~0.01.
    teacher = SelfPacedGamma(SelfPacedGammaParams())
    _run(teacher, lambda v: 1000.0 * v, 25)
    assert not teacher.target_reached
    assert 0.008 < teacher.mean() < 0.013


def test_the_teacher_works_over_any_latent():
    teacher = SelfPacedGamma(SelfPacedGammaParams(initial_shape=20, target_shape=2, rate=10, xi=1))
    assert teacher.mean() == pytest.approx(2.0)
    _run(teacher, lambda v: np.full(len(v), 5.0), 30)
    assert teacher.target_reached and teacher.mean() == pytest.approx(0.2)


def test_state_round_trip_continues_identically():
    a = SelfPacedGamma(SelfPacedGammaParams())
    _run(a, lambda v: np.full(len(v), 50.0), 2)
    a.observe(np.array([0.04, 0.05]), np.array([20.0, 30.0]))
    b = SelfPacedGamma(SelfPacedGammaParams())
    b.load_state_dict(a.state_dict())
    assert _run(a, lambda v: np.full(len(v), 50.0), 2, seed=9) == _run(
        b, lambda v: np.full(len(v), 50.0), 2, seed=9)
    assert a.log_state() == b.log_state()
    assert set(a.log_state()) == {"shape", "mean", "accepted", "rejected", "below_xi", "target_reached"}


def test_reduced_sampling_shares_one_value_per_iteration():
    teacher = ReducedSamplingGamma(SelfPacedGammaParams())
    values = teacher.sample(5, np.random.default_rng(1))
    assert len(set(values.tolist())) == 1
    _run(teacher, lambda v: np.full(len(v), 50.0), 1)
    assert teacher.shape < 50.0


def test_linear_ramps_over_two_thirds_then_holds():
    schedule = LinearSchedule(LinearParams(), CTX)
    seen = []
    for iteration in range(30):
        seen.append(schedule.sample(5, np.random.default_rng(0)))
        schedule.observe(seen[-1], np.zeros(5))
        schedule.end_iteration(iteration)
    means = [v[0] for v in seen]
    assert all(len(set(v.tolist())) == 1 for v in seen)
    assert means[0] == pytest.approx(0.05) and means[10] == pytest.approx(0.0255)
    assert means[20] == pytest.approx(0.001) and means[29] == pytest.approx(0.001)
    assert all(a >= b for a, b in zip(means, means[1:], strict=False))
    restored = LinearSchedule(LinearParams(), CTX)
    restored.load_state_dict(schedule.state_dict())
    assert restored.mean() == schedule.mean()


def test_point_steps_down_after_good_updates_only_and_is_floored():
    teacher = PointTeacher(PointParams())
    teacher.observe(np.zeros(30), np.full(30, 11.0))
    assert teacher.mean() == pytest.approx(0.049)
    teacher.observe(np.zeros(30), np.full(30, 9.0))
    assert teacher.mean() == pytest.approx(0.049)
    assert teacher.log_state() == {"mean": pytest.approx(0.049), "accepted": 1.0, "rejected": 1.0}
    teacher.observe(np.zeros(15), np.full(15, 11.0))
    assert teacher.mean() == pytest.approx(0.049)  # half a buffer: no update yet
    floored = PointTeacher(PointParams(initial=0.0015))
    for _ in range(3):
        floored.observe(np.zeros(30), np.full(30, 11.0))
    assert floored.mean() == 1e-8
    assert floored.log_state() == {"mean": 1e-8, "accepted": 3.0, "rejected": 0.0}


def test_the_log_counts_accepted_rejected_and_untried_updates(monkeypatch):
    """Cumulative counts, so an iteration whose count rose had that event (the report marks them)."""
    from scipy.optimize import OptimizeResult

    from qarl_bench.builtins.curricula import self_paced

    teacher = SelfPacedGamma(SelfPacedGammaParams())
    _run(teacher, lambda v: np.full(len(v), 9.0), 2)  # below xi: not tried
    _run(teacher, lambda v: np.full(len(v), 50.0), 3)  # accepted trust-region steps
    state = teacher.log_state()
    assert (state["below_xi"], state["accepted"], state["rejected"]) == (2, 3, 0)
    shape = teacher.shape
    # a failed solve whose point leaves the trust region is rejected: the distribution stays
    monkeypatch.setattr(self_paced, "minimize", lambda *a, **k: OptimizeResult(
        x=np.array([np.log(shape / 3)]), success=False))
    assert not teacher.update(np.array([0.04, 0.05]), np.array([50.0, 50.0]))
    state = teacher.log_state()
    assert (state["below_xi"], state["accepted"], state["rejected"]) == (2, 3, 1)
    assert teacher.shape == shape
