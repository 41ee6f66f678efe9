"""How many seeds (and how many iterations) a comparison needs, from the spread the run measured,
with the plan's CPU-hours for that design.

Seeds: per pair and measure, the fewest seeds per side and environment at which the two-sided
stratified Mann-Whitney test at level 1 - confidence rejects in 80% of simulated designs, each
design drawn from the smoothed bootstrap of the run's own seeds (``aggregate.seeds_needed``). The
smoothing widens a handful of seeds' spread, so the count errs on the side of more seeds.

Iterations: from the learning curves, whether the reference's nominal return was still rising over
the last third of the iterations (then the run stopped before its plateau, and more iterations than
it ran are needed before a comparison at a plateau; a count cannot be read off a rising curve); and,
for a self-paced Gamma teacher (QARL's), how many of its trust-region steps to the target it took,
and the iterations the rest takes at that pace.

CPU-hours: the plan's estimate (``run.cost``) of the suite file's profile with that many seeds, on
this host, from its cached calibration; not priced where the suite file or a calibration is missing.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from qarl_bench.report import aggregate
from qarl_bench.report.context import ReportContext, Section, Table
from qarl_bench.report.measures import comparison_measures

if TYPE_CHECKING:
    from qarl_bench.registry import Registry

DASH = "–"
POWER = 0.8


def _pairs(ctx: ReportContext) -> list[tuple[str, str]]:
    """Each algorithm against the reference, and the pairs of the paper's claims."""
    from qarl_bench.report.verdicts import CLAIMS

    present = ctx.data.algorithms()
    ref = ctx.config.reference
    pairs = [(a, ref) for a in present if a != ref and ref in present]
    pairs += [(c.above, c.below) for c in CLAIMS if c.above in present and c.below in present]
    out = []
    for a, b in pairs:
        if (a, b) not in out and (b, a) not in out:
            out.append((a, b))
    return out


@lru_cache(maxsize=32)
def _plan_cpu_s(suite_file: str, profile: str | None, overrides: tuple[str, ...],
                seeds: int, registry: Registry) -> float | str:
    """The plan's CPU seconds for the profile with ``seeds`` seeds, or why it is not priced. The one
    call site of the cost estimator (``run.cost``) in the report."""
    from qarl_bench.run import cost
    from qarl_bench.suite.resolve import resolve_file

    if not Path(suite_file).is_file():
        return f"the suite file {suite_file} is not here"
    try:
        plan = resolve_file(suite_file, profile, registry, overrides=(*overrides, f"seeds={seeds}"))
    except Exception as exc:  # noqa: BLE001 - a suite file that changed since the run
        return f"the suite file no longer resolves ({str(exc).splitlines()[0][:80]})"
    cal = cost.calibration(plan.trials, measure=False)
    if cal is None:
        return ("this host's cached calibration does not cover the profile's tasks (`qarl-bench "
                "plan` on the suite file and profile measures them)")
    return cost.estimate(plan, 1, cal, None, registry).cpu_s


def _price(manifest: dict[str, Any], seeds: int | None, registry: Registry) -> str:
    if seeds is None:
        return DASH
    suite_file = manifest.get("suite_file")
    if not suite_file:
        return "not priced: the manifest names no suite file"
    got = _plan_cpu_s(str(suite_file), manifest.get("profile"),
                      tuple(manifest.get("overrides") or ()), int(seeds), registry)
    if isinstance(got, str):
        return f"not priced: {got}"
    from qarl_bench.run.cost import hours

    return f"{hours(got)} CPU-hours"


def rising(ctx: ReportContext) -> list[str]:
    """One sentence per environment on whether the reference's nominal curve was still rising."""
    data, ref = ctx.data, ctx.config.reference
    lines = []
    for env in data.environments():
        curves = []
        for t in data.done(env, ref):
            points = data.curve(t, "return/nominal")
            if points:
                curves.append({p.iteration: p.value for p in points})
        if not curves:
            continue
        iterations = sorted(set.intersection(*(set(c) for c in curves)))
        if len(iterations) < 3:
            continue
        mean = np.array([np.mean([c[i] for c in curves]) for i in iterations])
        tail = iterations[-max(3, len(iterations) // 3):]
        slope = np.polyfit(tail, mean[-len(tail):], 1)[0]
        if slope > 0:
            lines.append(
                f"{env}: {ref}'s nominal return was still rising over the last {len(tail)} of its "
                f"{len(iterations)} iterations ({slope:+.3g} per iteration, mean over "
                f"{len(curves)} seeds): the run stopped before its plateau, so a comparison at a "
                f"plateau needs more than {len(iterations)} iterations; how many cannot be read "
                "off a curve that still rises.")
        else:
            lines.append(f"{env}: {ref}'s nominal return was flat or falling over the last "
                         f"{len(tail)} of its {len(iterations)} iterations ({slope:+.3g} per "
                         "iteration): more iterations are not what this comparison lacks.")
    return lines


def teacher_steps(shape: float, params: dict[str, Any]) -> int | None:
    """Trust-region steps a self-paced Gamma teacher needs from ``shape`` to its target: each step
    the largest move toward the target with KL(new || old) <= epsilon, until KL(current || target)
    < target_kl (``builtins.curricula.self_paced``; the rate is fixed, only the shape moves). None
    when the parameters are not a self-paced Gamma teacher's."""
    from scipy.optimize import brentq
    from scipy.special import digamma, gammaln

    try:
        target, epsilon, done_kl = (float(params["target_shape"]), float(params["epsilon"]),
                                    float(params.get("target_kl", 0.01)))
    except (KeyError, TypeError, ValueError):
        return None

    def kl(a: float, b: float) -> float:  # KL(Gamma(a, r) || Gamma(b, r)), the same rate r
        return float((a - b) * digamma(a) - gammaln(a) + gammaln(b))

    steps = 0
    while kl(shape, target) >= done_kl and steps < 10_000:
        old = shape
        if kl(target, old) <= epsilon:
            shape = target
        else:
            lo, hi = sorted((target, old))
            shape = brentq(lambda x, old=old: kl(x, old) - epsilon, lo, hi)
        steps += 1
    return steps


def curriculum_pace(ctx: ReportContext) -> list[str]:
    """Per environment and algorithm with a self-paced Gamma teacher: the steps its seeds took of
    the ones to the target, and the iterations reaching the target takes at that pace."""
    data, lines = ctx.data, []
    for env in data.environments():
        for alg in data.algorithms():
            taken, total, iterations = [], [], []
            for t in data.done(env, alg):
                params = t.config.get("curriculum_params") or {}
                accepted = data.curve(t, "curriculum/accepted")
                means = data.curve(t, "curriculum/mean")
                if not accepted or not means or "initial_shape" not in params:
                    continue
                rate = float(params.get("rate", 1.0))
                left = teacher_steps(means[-1].value * rate, params)
                first = teacher_steps(float(params["initial_shape"]), params)
                if left is None or first is None:
                    continue
                taken.append(first - left)
                total.append(first)
                iterations.append(max(p.iteration for p in accepted) + 1)
            if not taken:
                continue
            done, steps, its = float(np.mean(taken)), float(np.mean(total)), float(np.mean(iterations))
            if done <= 0:
                lines.append(f"{env}, {alg}: the self-paced teacher took none of the {steps:.0f} "
                             f"steps to its target in {its:.0f} iterations: how many it needs "
                             "cannot be told from a teacher that has not moved.")
                continue
            lines.append(
                f"{env}, {alg}: the self-paced teacher took {done:.3g} of the {steps:.0f} "
                f"trust-region steps from its initial to its target distribution in {its:.0f} "
                f"iterations (mean over {len(taken)} seeds); at that pace it reaches the target after "
                f"about {its * steps / done:.0f} iterations (every remaining step taken at the trust "
                "region's full size), and the comparison the paper makes is at the target.")
    return lines


def section(ctx: ReportContext) -> Section | None:
    data, c = ctx.data, ctx.config
    pairs = _pairs(ctx)
    if not pairs:
        return None
    manifest = next((m["manifest"] for _, m in data.runs if isinstance(m.get("manifest"), dict)),
                    {})
    envs = data.environments()
    alpha = 1 - c.confidence
    rows = []
    for a, b in pairs:
        for m in comparison_measures(data, c.cvar):
            x, y = data.matrix(a, envs, m.score), data.matrix(b, envs, m.score)
            if not aggregate._paired_tasks(x, y):
                continue
            rng = aggregate.rng_for(c.bootstrap_seed, "seeds-needed", a, b, m.key)
            found = aggregate.seeds_needed(x, y, alpha, POWER, rng=rng)
            seeds = (str(found.seeds) if found.seeds is not None else
                     f"> {aggregate.SEED_COUNTS[-1]}")
            rows.append((f"{a} vs {b}", m.label,
                         DASH if not np.isfinite(found.effect) else f"{found.effect:+.2f}",
                         seeds, DASH if not np.isfinite(found.power) else f"{found.power:.0%}",
                         _price(manifest, found.seeds, ctx.registry)))
    if not rows:
        return None
    table = Table(
        "seeds-needed", "Seeds a comparison needs",
        f"Per pair and measure: the effect the run measured (Cohen's d, pooled sd, mean over "
        f"environments), the fewest seeds per side and environment (of "
        f"{', '.join(map(str, aggregate.SEED_COUNTS))}) at which a two-sided stratified "
        f"Mann-Whitney test at the {alpha:g} level rejects in {POWER:.0%} of 1,000 simulated runs, "
        "each seed drawn from the smoothed bootstrap of the run's seeds (which widens their "
        "spread: more seeds rather than fewer), the power reached there (at "
        f"{aggregate.SEED_COUNTS[-1]} seeds where even that many fall short), and the plan's CPU-hours "
        "for the suite's profile with that many seeds on this host (every trial of the profile, "
        "at its budget).", ("pair", "measure", "effect d", "seeds needed", "power", "cost"),
        tuple(rows), 2)
    text = (*rising(ctx), *curriculum_pace(ctx)) or (
        "Iterations: the store has no learning curves of the reference, so how far its return was "
        "from a plateau is not known.",)
    return Section("What a decisive run needs", text, (table,))
