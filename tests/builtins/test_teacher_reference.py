"""Regression test of the self-paced teacher against an independent statement of the authors' update.

``authors_update`` restates the update of the QARL code's Gamma teacher with a fixed rate (its
``update_temperature_distribution``), written from its description, not from our implementation:

- the search variable is the shape (concentration) k itself, bounded below by 1e-8 while the target
  is not reached; our teacher searches over log k instead;
- objective KL(p_k || p_target), analytic gradient, no Hessian (trust-constr's default BFGS
  approximation, for the constraints as well); gtol 1e-4, xtol 1e-6;
- constraints KL(p_k || p_old) <= epsilon and mean_i[p_k(a_i) / p_old(a_i) * J_i] >= xi, both with
  ``keep_feasible=True``;
- it only optimises when the estimate at the current shape (plain mean of J) reaches xi;
- acceptance: the solver's success, or else every constraint and the bound hold and the objective
  improved (the rule the authors state; their code compares the objective against a (value,
  gradient) tuple there, which we do not copy).

Both teachers are fed the same fixed (temperature, return) data, update by update, for >= 10 updates;
the tolerance ours must keep is stated in ``assert_follows``. Measured: each update lands within
0.04-0.5 % of the authors' while the shape is above 5 (the authors' solver stops slightly inside the
trust region, KL 0.49-0.497 instead of ours' 0.4993), 1-4 % nearer the target, where their solver stops
early on the flat objective; the largest KL between the two trajectories is 0.0034; both reach the
target in 13 updates.
"""

import numpy as np
import pytest
import torch
from scipy.optimize import Bounds, NonlinearConstraint, minimize
from torch.distributions import Gamma, kl_divergence

from qarl_bench.builtins.curricula import SelfPacedGamma, SelfPacedGammaParams

RATE, EPSILON, TARGET, INITIAL, TARGET_KL, SHAPE_LB = 1000.0, 0.5, 1.0, 50.0, 0.01, 1e-8
TOLERANCE = 0.01  # relative, of the final shapes
STEP_TOLERANCE = 0.01  # relative, of one update's result from the same shape and data (shape >= 5)


def _gamma(shape) -> Gamma:
    return Gamma(torch.as_tensor(shape, dtype=torch.float64), torch.tensor(RATE, dtype=torch.float64))


def _value_and_grad(fn):
    def call(x):
        k = torch.tensor(float(np.ravel(x)[0]), dtype=torch.float64, requires_grad=True)
        out = fn(k)
        (g,) = torch.autograd.grad(out, k)
        return float(out.detach()), np.array([float(g)])
    return call


def authors_update(shape: float, temps: np.ndarray, returns: np.ndarray, xi: float) -> float:
    """The shape after one update of the authors' teacher from (temperature, return) pairs."""
    old = _gamma(shape)
    a = torch.as_tensor(temps, dtype=torch.float64)
    j = torch.as_tensor(returns, dtype=torch.float64)
    old_log_prob = old.log_prob(a)

    kl_old = _value_and_grad(lambda k: kl_divergence(_gamma(k), old))
    perf = _value_and_grad(lambda k: ((_gamma(k).log_prob(a) - old_log_prob).exp() * j).mean())
    target = _gamma(TARGET)
    objective = _value_and_grad(lambda k: kl_divergence(_gamma(k), target))

    constraints = [
        NonlinearConstraint(lambda x: kl_old(x)[0], -np.inf, EPSILON, jac=lambda x: kl_old(x)[1],
                            keep_feasible=True),
        NonlinearConstraint(lambda x: perf(x)[0], xi, np.inf, jac=lambda x: perf(x)[1],
                            keep_feasible=True),
    ]
    if objective([shape])[0] > TARGET_KL:
        bounds = Bounds([SHAPE_LB], [np.inf], keep_feasible=True)
        x0 = np.clip([shape], SHAPE_LB, np.inf)
    else:
        bounds, x0 = None, np.array([shape])
    if perf(x0)[0] < xi:
        return shape  # frozen: the estimate does not reach xi
    res = minimize(objective, x0, method="trust-constr", jac=True, bounds=bounds,
                   constraints=constraints, options={"gtol": 1e-4, "xtol": 1e-6})
    if res.success:
        return float(res.x[0])
    feasible = all(c.lb <= c.fun(res.x) <= c.ub for c in constraints)
    in_bounds = bounds is None or bool(np.all(bounds.lb <= res.x))
    if feasible and in_bounds and res.fun < objective(x0)[0]:
        return float(res.x[0])
    return shape


def returns_of(temps: np.ndarray, case: str, rng: np.random.Generator) -> np.ndarray:
    if case == "easy":  # always well above xi: only the trust region limits the steps
        return 50.0 + rng.normal(0.0, 1.0, temps.shape)
    # a stronger adversary (lower temperature) lowers the return: the performance constraint binds
    return 4.0 + 200.0 * temps + rng.normal(0.0, 0.5, temps.shape)


def kl(p: float, q: float) -> float:
    return float(kl_divergence(_gamma(p), _gamma(q)))


def trajectories(case: str, xi: float, updates: int) -> tuple[list[float], list[float], list[float]]:
    """Shapes after each update of ours and of the authors', both fed the same data (drawn from the
    authors' current distribution), and the authors' shape after one update from *our* current shape
    and the same data (the per-update comparison, free of accumulated drift)."""
    ours = SelfPacedGamma(SelfPacedGammaParams(initial_shape=INITIAL, target_shape=TARGET, rate=RATE,
                                               epsilon=EPSILON, xi=xi, target_kl=TARGET_KL))
    theirs = INITIAL
    rng = np.random.default_rng(7)
    path_ours, path_theirs, from_ours = [ours.shape], [theirs], [ours.shape]
    for _ in range(updates):
        temps = rng.gamma(theirs, 1.0 / RATE, size=30)
        returns = returns_of(temps, case, rng)
        from_ours.append(authors_update(ours.shape, temps, returns, xi))
        ours.update(temps, returns)
        theirs = authors_update(theirs, temps, returns, xi)  # it goes on updating near the target
        path_ours.append(ours.shape)
        path_theirs.append(theirs)
    return path_ours, path_theirs, from_ours


def assert_follows(ours: list[float], theirs: list[float], from_ours: list[float]) -> None:
    """The stated tolerance: at every update KL(ours || authors') <= TARGET_KL, the threshold below
    which the teacher itself treats two distributions as the same; and each single update, from the
    same shape and data, within STEP_TOLERANCE of the authors' shape while the shape is >= 5 (nearer
    the target the authors' solver stops early on the flat objective, 1-4 % short)."""
    gaps = [kl(a, b) for a, b in zip(ours, theirs, strict=True)]
    assert max(gaps) <= TARGET_KL, list(zip(ours, theirs, gaps, strict=True))
    for k, theirs_step in zip(ours, from_ours, strict=True):
        if theirs_step >= 5:
            assert k == pytest.approx(theirs_step, rel=STEP_TOLERANCE), (k, theirs_step)


def test_it_follows_the_authors_update_to_the_target():
    ours, theirs, from_ours = trajectories("easy", xi=10.0, updates=16)
    assert_follows(ours, theirs, from_ours)
    assert theirs[1] == pytest.approx(43.3, abs=0.05) and ours[1] == pytest.approx(43.3, abs=0.05)
    reached_ours = next(i for i, k in enumerate(ours) if k == TARGET)
    reached_theirs = next(i for i, k in enumerate(theirs) if kl(k, TARGET) < TARGET_KL)
    assert reached_ours == reached_theirs == 13  # 50 -> 43.3 -> ... -> 1.0 in 13 updates on both
    assert theirs[-1] == pytest.approx(TARGET, rel=TOLERANCE)


@pytest.mark.parametrize("xi", [6.0, 8.0])
def test_it_follows_the_authors_update_where_the_performance_constraint_binds(xi):
    ours, theirs, from_ours = trajectories("hard", xi=xi, updates=12)
    assert_follows(ours, theirs, from_ours)
    assert theirs[-1] > 5 * TARGET  # it stopped short of the target: the constraint bound
    assert len({round(k, 6) for k in theirs}) >= 5  # and it moved before it did


def test_both_stay_when_the_estimate_is_below_xi():
    ours, theirs, _ = trajectories("hard", xi=30.0, updates=10)
    assert ours == theirs == [INITIAL] * 11
