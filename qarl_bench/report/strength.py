"""How hard the game is: per task, the adversary's force bound in units of the pushed bodies' weight,
and what a trained reference protagonist returns against a random adversary at that bound.

The bound and the pushed bodies come from the environment declaration stored with every trial; each
body's mass and the gravity from the environment's own MuJoCo model, built once per task (no episode
is played). The random-adversary return is read from evaluation rows whose kind names a random
adversary (e.g. a threat evaluation point ``random``), when the store has them; otherwise the table
says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from qarl_bench.report.context import ReportContext, Table
from qarl_bench.report.nominal import _decl, built_model

if TYPE_CHECKING:
    from qarl_bench.registry import Registry


@dataclass(frozen=True)
class Push:
    body: str
    bound: float  # N per axis
    axes: tuple[str, ...]
    mass: float  # kg, the body's own
    weight: float  # N: mass times the model's gravity

    @property
    def ratio(self) -> float:
        return self.bound / self.weight if self.weight > 0 else float("nan")


def pushes(config: dict[str, Any], registry: Registry) -> list[Push] | None:
    """The pushed bodies of one stored trial config with their bound and weight (its model built by
    ``registry``'s component); None when the environment has no adversary or cannot be built here."""
    decl = _decl(config)
    if decl is None or decl.adversary is None or getattr(decl.adversary, "kind", "force") != "force":
        return None  # an action or observation adversary pushes no body
    with built_model(decl, registry) as model:
        if model is None:
            return None
        try:
            names = [model.body(i).name for i in range(model.nbody)]
            g = float(np.linalg.norm(model.opt.gravity))
            out = []
            for body, axes in decl.adversary.bodies.items():
                mass = float(model.body_mass[names.index(body)])
                out.append(Push(body, float(decl.adversary.bound_of(body)), tuple(axes), mass, mass * g))
            return out
        except Exception:  # noqa: BLE001 - a model this reader does not understand
            return None


def random_series(ctx: ReportContext) -> list[tuple[str, str | None]]:
    """(kind, parameter_1) of the evaluation rows against a random adversary: a kind that names one
    (``random``, ``random:force``, ...) or a row whose parameter does (a threat kind's point
    ``random``). The lookup is by name, so that it holds however a threat evaluation names them."""
    found = set()
    for rows in ctx.data.evaluations.values():
        for r in rows:
            named = [r.kind, r.parameter_1 or "", r.parameter_2 or ""]
            if any("random" in str(x).lower() for x in named):
                found.add((r.kind, r.parameter_1))
    return sorted(found, key=lambda k: (k[0], k[1] or ""))


def _label(series: tuple[str, str | None]) -> str:
    kind, parameter = series
    return kind if not parameter else f"{kind} {parameter}"


def _score(ctx: ReportContext, trial, series: tuple[str, str | None]) -> float:
    values = [r.return_mean for r in ctx.data.rows(trial, series[0]) if r.parameter_1 == series[1]]
    return float(np.mean(values)) if values else float("nan")


def strength_table(ctx: ReportContext) -> Table | None:
    data, ref = ctx.data, ctx.config.reference
    series = random_series(ctx)
    kinds = [_label(k) for k in series]
    rows = []
    for env in data.environments():
        trial = next((t for t in data.trials if t.environment == env and t.config.get("environment")),
                     None)
        found = pushes(trial.config, ctx.registry) if trial is not None else None
        if not found:
            continue
        bodies = "; ".join(f"{p.body} ({'/'.join(p.axes)}): {p.bound:g} N = {p.ratio:.2f} x its "
                           f"weight ({p.mass:.3g} kg)" for p in found)
        cells = []
        for one in series:
            done = data.done(env, ref)
            values = [s for t in done if np.isfinite(s := _score(ctx, t, one))]
            cells.append("–" if not values else
                         f"{np.mean(values):.1f} ({min(values):.1f} to {max(values):.1f}, n={len(values)})")
        nominal = [s for t in data.done(env, ref) if np.isfinite(s := data.point_score(t, "nominal"))]
        rows.append((env, bodies,
                     "–" if not nominal else f"{np.mean(nominal):.1f}", *cells))
    if not rows:
        return None
    random_words = (
        f" {', '.join(kinds)}: {ref}'s mean return against a random adversary at the bound, with "
        "the range over seeds." if kinds else
        " This store has no evaluation against a random adversary, so only the bound is shown.")
    return Table(
        "strength", "How strong the adversary is",
        "Per task, each pushed body with its axes, the adversary's force bound per axis in newtons "
        "and in units of that body's own weight (its mass in the MuJoCo model times gravity), and "
        f"{ref}'s mean nominal return for scale." + random_words,
        ("environment", "pushed bodies: bound", f"{ref} nominal", *kinds), tuple(rows), 1)
