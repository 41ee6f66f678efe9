"""The figures as a reader sees them, read back from the matplotlib objects: every axis labelled with
its unit, the nominal value marked, panels named in words on one y range, both x axes of a learning
curve, legends beside the data, and a grid figure laid out to stay legible."""

from __future__ import annotations

import json
import sqlite3
import struct

import pytest

from qarl_bench.report import ReportConfig
from qarl_bench.report.context import ReportContext
from qarl_bench.report.data import load
from qarl_bench.report.figures import all_figures


@pytest.fixture(scope="module")
def figures(tmp_path_factory, registry):
    """The hand-written store with the cartpole declaration of the mujoco suite in its configs."""
    from qarl_bench.suite.resolve import resolve_file

    from .conftest import write_store

    plan = resolve_file("suites/mujoco.yaml", "smoke")
    decl = next(t.environment for t in plan.trials if t.env_id == "cartpole-swingup")
    run = tmp_path_factory.mktemp("figures") / "mujoco-quick"
    run.mkdir()
    write_store(run / "results.sqlite")
    db = sqlite3.connect(run / "results.sqlite")
    db.execute("UPDATE trials SET config = ? WHERE environment = 'cartpole-swingup'",
               (json.dumps({"environment": decl.model_dump(mode="json")}),))
    db.commit()
    db.close()
    metrics = {n: registry.get("metric", n) for n in registry.names("metric")}
    ctx = ReportContext(load([run]), ReportConfig(bootstrap=50), run, metrics,
                        build_figures=all_figures, registry=registry)
    return ctx.figures


def _plot_axes(fig):
    return [ax for ax in fig.mpl.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]


def test_every_axis_of_every_figure_is_labelled(figures):
    count = 0
    for group in figures.values():
        for fig in group:
            for ax in _plot_axes(fig):
                assert ax.get_xlabel() and ax.get_ylabel(), (fig.name, ax.get_title())
                assert ax.get_legend() is None, fig.name  # legends sit beside the data
                count += 1
            for bar in (ax for ax in fig.mpl.axes if ax.get_label() == "<colorbar>"):
                assert bar.get_ylabel() == "return (undiscounted, per episode)"
    assert count >= 15


def test_sweeps_have_units_and_the_nominal_value(figures):
    sweep = {f.name: f for f in figures["sweeps"]}["sweep-cartpole-swingup-pole_mass.png"]
    (ax,) = _plot_axes(sweep)
    assert ax.get_xlabel() == "pole_mass (kg)"
    assert ax.get_ylabel() == "return (undiscounted, per episode)"
    dashed = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert len(dashed) == 1 and dashed[0].get_xdata()[0] == pytest.approx(0.1)  # dm_control's pole
    assert "nominal 0.1" in [t.get_text() for t in sweep.mpl.legends[0].get_texts()]
    assert "Dashed line: the nominal value (pole_mass 0.1)" in sweep.caption
    # no declaration stored for walker: no unit, no mark, and the caption says so
    walker = {f.name: f for f in figures["sweeps"]}["sweep-walker-walk-friction.png"]
    (ax,) = _plot_axes(walker)
    assert ax.get_xlabel() == "friction"
    assert "Nominal value of friction not known here: not marked." in walker.caption


def test_learning_curves_against_iteration_and_env_steps_on_one_y_range(figures):
    fig = {f.name: f for f in figures["curves"]}["curves-cartpole-swingup.png"]
    axes = _plot_axes(fig)
    assert [ax.get_xlabel() for ax in axes] == ["training iteration"] * 2 + [
        "environment steps (every training phase)"] * 2
    assert [ax.get_title() for ax in axes[:2]] == ["no adversary", "against its current adversary"]
    assert len({ax.get_ylim() for ax in axes}) == 1
    assert max(axes[2].get_lines()[0].get_xdata()) == 4000  # the fixture's env steps
    assert "bottom row against the environment steps" in fig.caption
    assert [t.get_text() for t in fig.mpl.legends[0].get_texts()] == ["sac", "qarl", "rarl"]


def test_curriculum_panels_are_named_in_words_with_markers_in_the_legend(figures):
    fig = figures["curriculum"][0]
    (ax,) = _plot_axes(fig)
    assert ax.get_title() == "the curriculum's mean value"
    assert "temperature" in ax.get_ylabel() and "/" not in ax.get_title()
    legend = [t.get_text() for t in fig.mpl.legends[0].get_texts()]
    assert legend == ["qarl", "accepted", "rejected"]


def _png_size(png: bytes) -> tuple[int, int]:
    return struct.unpack(">II", png[16:24])


def test_grid_panels_wrap_to_stay_legible(figures, tmp_path, registry, make_store):
    fig = figures["grids"][0]
    width, height = _png_size(fig.png)
    assert width <= 1000 and height >= 250
    axes = _plot_axes(fig)
    assert [ax.get_xlabel() for ax in axes] == ["cart_mass (kg)"] * 3
    assert "White cross: the nominal values (pole_mass 0.1, cart_mass 1)" in fig.caption
    # six algorithms: two rows of three, not one strip
    from . import conftest

    algorithms = dict(conftest.ALGORITHMS, cat=80.0, mixedne=70.0, force=60.0)
    run = tmp_path / "six"
    run.mkdir()
    original = conftest.ALGORITHMS
    conftest.ALGORITHMS = algorithms
    try:
        make_store(run / "results.sqlite", envs={"walker-walk": conftest.ENVS["walker-walk"]})
    finally:
        conftest.ALGORITHMS = original
    metrics = {n: registry.get("metric", n) for n in registry.names("metric")}
    ctx = ReportContext(load([run]), ReportConfig(bootstrap=20), run, metrics,
                        build_figures=all_figures, registry=registry)
    six = ctx.figures["grids"][0]
    rows = {round(ax.get_position().y0, 3) for ax in _plot_axes(six)}
    assert len(_plot_axes(six)) == 6 and len(rows) == 2
    assert _png_size(six.png)[0] <= 1000


def test_three_seeds_draw_ranges_labelled_as_such_not_bootstrap_bars(figures):
    (fig,) = figures["aggregate"]
    assert "bars: the range of the scores, lowest to highest (not a confidence interval" in fig.caption
    assert "bootstrap CIs" not in fig.caption
    # one bar per algorithm and measure, SAC's included, even where every seed scores the same
    nominal = fig.mpl.axes[0]
    assert len([line for line in nominal.get_lines() if line.get_linewidth() == 6]) == 3
    for group in ("curves", "sweeps"):
        for f in figures[group]:
            assert "band: the range of the seeds" in f.caption and "bootstrap CI" not in f.caption
