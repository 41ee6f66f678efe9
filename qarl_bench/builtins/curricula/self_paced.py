"""The self-paced Gamma teacher of QARL, over any positive latent (a temperature, or the latent
that Force-Curriculum maps to a force budget).

The latent follows Gamma(shape k, rate); only k moves. When M (value, discounted return) pairs are
buffered, the teacher solves

    min_k  KL(p_k || p_target)
    s.t.   KL(p_k || p_old) <= epsilon
           mean_i [p_k(v_i) / p_old(v_i) * J_i] >= xi

with ``scipy.optimize.minimize(method="trust-constr")`` over log k (so k stays positive), with
gradients and Hessians by autograd, and clears the buffer. It only tries when the current
performance, mean_i J_i, already reaches xi. A step is taken on success, or on failure when every
constraint holds and the objective improved. Once KL(p_k || p_target) < 0.01 the target is reached:
the teacher then samples from the target and stops updating (``after_target: continue``: it goes on
updating from where it is, as the authors' code does).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import torch
from scipy.optimize import NonlinearConstraint, minimize
from torch.distributions import Gamma, kl_divergence

from qarl_bench.api import Curriculum, CurriculumContext
from qarl_bench.builtins.curricula.params import SelfPacedGammaParams


def _gamma(shape: torch.Tensor | float, rate: float) -> Gamma:
    shape = torch.as_tensor(shape, dtype=torch.float64)
    return Gamma(shape, torch.as_tensor(rate, dtype=torch.float64))


class _Scalar:
    """f(log k) with its gradient and Hessian by autograd, in scipy's calling conventions."""

    def __init__(self, fn):
        self.fn = fn

    def _t(self, x: np.ndarray) -> torch.Tensor:
        return torch.tensor(float(x[0]), dtype=torch.float64, requires_grad=True)

    def value(self, x: np.ndarray) -> float:
        return float(self.fn(torch.tensor(float(x[0]), dtype=torch.float64)))

    def grad(self, x: np.ndarray) -> np.ndarray:
        t = self._t(x)
        (g,) = torch.autograd.grad(self.fn(t), t)
        return np.array([float(g)])

    def hess(self, x: np.ndarray) -> np.ndarray:
        t = self._t(x)
        (g,) = torch.autograd.grad(self.fn(t), t, create_graph=True)
        (h,) = torch.autograd.grad(g, t)
        return np.array([[float(h)]])


class SelfPacedGamma(Curriculum):
    """The QARL teacher: one instance per seed."""

    def __init__(self, params: SelfPacedGammaParams, ctx: CurriculumContext | None = None):
        self.params = params
        self.shape = params.initial_shape
        self.target_reached = False
        self.accepted = 0  # accepted updates so far
        self.attempts = 0  # updates solved (performance reached xi)
        self.updates = 0  # times M pairs were collected
        self.below_xi = 0  # updates not tried: the performance estimate was below xi
        self.last_accepted = False
        self._values: list[float] = []
        self._returns: list[float] = []
        self._check_target()

    # --- the Curriculum contract -------------------------------------------------------------------
    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.gamma(self.shape, 1.0 / self.params.rate, size=n)

    def observe(self, values: np.ndarray, returns: np.ndarray) -> None:
        self._values += [float(v) for v in np.ravel(values)]
        self._returns += [float(r) for r in np.ravel(returns)]
        if len(self._values) >= self.params.buffer_size:
            self.last_accepted = self.update(np.array(self._values), np.array(self._returns))
            self._values, self._returns = [], []

    def mean(self) -> float:
        return self.shape / self.params.rate

    def log_state(self) -> dict[str, float]:
        """The state, and the update attempts so far (cumulative counts: an iteration whose count rose
        had that event): accepted, rejected (solved but not taken), below_xi (not tried)."""
        return {
            "shape": float(self.shape),
            "mean": self.mean(),
            "accepted": float(self.accepted),
            "rejected": float(self.attempts - self.accepted),
            "below_xi": float(self.below_xi),
            "target_reached": float(self.target_reached),
        }

    def state_dict(self) -> dict[str, Any]:
        return {
            "shape": self.shape, "target_reached": self.target_reached, "accepted": self.accepted,
            "attempts": self.attempts, "updates": self.updates, "below_xi": self.below_xi,
            "last_accepted": self.last_accepted,
            "values": list(self._values), "returns": list(self._returns),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.shape, self.target_reached = state["shape"], state["target_reached"]
        self.accepted, self.attempts = state["accepted"], state["attempts"]
        self.updates, self.last_accepted = state["updates"], state["last_accepted"]
        self.below_xi = state.get("below_xi", 0)  # checkpoints written before it was counted
        self._values, self._returns = list(state["values"]), list(state["returns"])

    # --- the teacher -------------------------------------------------------------------------------
    def kl(self, shape_p: float, shape_q: float) -> float:
        """KL(Gamma(shape_p, rate) || Gamma(shape_q, rate))."""
        rate = self.params.rate
        return float(kl_divergence(_gamma(shape_p, rate), _gamma(shape_q, rate)))

    def _check_target(self) -> None:
        if self.kl(self.shape, self.params.target_shape) < self.params.target_kl:
            self.target_reached = True
            if self.params.after_target == "snap":
                self.shape = self.params.target_shape

    def update(self, values: np.ndarray, returns: np.ndarray) -> bool:
        """One teacher step from M pairs; True when the distribution moved."""
        self.updates += 1
        p = self.params
        if self.target_reached and p.after_target == "snap":
            return False
        if float(np.mean(returns)) < p.xi:
            self.below_xi += 1
            return False
        self.attempts += 1
        rate, old = p.rate, self.shape
        v = torch.as_tensor(values, dtype=torch.float64)
        j = torch.as_tensor(returns, dtype=torch.float64)
        old_log_prob = _gamma(old, rate).log_prob(v)
        target = _gamma(p.target_shape, rate)

        def objective(log_k):
            return kl_divergence(_gamma(log_k.exp(), rate), target)

        def trust(log_k):
            return kl_divergence(_gamma(log_k.exp(), rate), _gamma(old, rate))

        def performance(log_k):
            weights = (_gamma(log_k.exp(), rate).log_prob(v) - old_log_prob).exp()
            return (weights * j).mean()

        f, c_kl, c_perf = _Scalar(objective), _Scalar(trust), _Scalar(performance)
        constraints = [
            NonlinearConstraint(c_kl.value, -np.inf, p.epsilon, jac=c_kl.grad,
                                hess=lambda x, w: w[0] * c_kl.hess(x)),
            NonlinearConstraint(c_perf.value, p.xi, np.inf, jac=c_perf.grad,
                                hess=lambda x, w: w[0] * c_perf.hess(x)),
        ]
        x0 = np.array([np.log(old)])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trust-constr warns about delta_grad == 0 in 1-D
            res = minimize(f.value, x0, jac=f.grad, hess=f.hess, method="trust-constr",
                           constraints=constraints, options={"maxiter": 200, "gtol": 1e-8,
                                                             "xtol": 1e-10})
        x = res.x
        feasible = c_kl.value(x) <= p.epsilon and c_perf.value(x) >= p.xi
        improved = f.value(x) < f.value(x0)
        if not (res.success or (feasible and improved)):
            return False
        self.shape = float(np.exp(x[0]))
        self.accepted += 1
        self._check_target()
        return True


def default_teacher(ctx: CurriculumContext) -> SelfPacedGamma:
    """The self-paced Gamma teacher at its defaults (QARL's): the ``fallback_curriculum`` of QARL and
    Force-Curriculum built without a curriculum (directly, e.g. in a test)."""
    return SelfPacedGamma(SelfPacedGammaParams(), ctx)


class ReducedSamplingGamma(SelfPacedGamma):
    """The same teacher, but one value per iteration shared by all its episodes."""

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.full(n, rng.gamma(self.shape, 1.0 / self.params.rate))
