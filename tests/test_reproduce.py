"""Figures (pendubot.plots), the section IV report (pendubot.report) and Disturbance.paper().

Short runs (1 s) keep this file fast.  Expected values come from independent sources: the
results themselves (a figure must show what the run holds), direct calls of ``simulate`` (the
report must print what the runs give), hand-written membership triangles, and defining
properties (an envelope keeps every bin's extremes).
"""

from __future__ import annotations

import inspect
import json
import math
import re
import struct

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

import pendubot as pb
from pendubot.plots import (
    COLORS,
    envelope,
    fig2_memberships,
    fig5_tracking,
    fig6_error,
    fig7_control,
    fig8_disturbance,
    fig_q1,
    save_figure,
)
from pendubot.report import EXTRA_SECTIONS_MARKER, FIGURE_FILES, ReportSection, reproduce

DURATION = 1.0
DT = 5e-5
# A divergence threshold the sliding-mode run crosses within DURATION (its q1 speeds up to
# several rad/s in the first second) while the TS run stays below it: a short diverged run.
LOW_MAX_SPEED = 5.0
PULSES = pb.Disturbance((pb.TorquePulse(0.3, 0.1, 1.5), pb.TorquePulse(0.6, 0.1, -1.5)))


@pytest.fixture(scope="module")
def designs(ts_paper, smc_paper):
    """The paper's two designs (session fixtures of conftest.py, on the Table 1 plant)."""
    return ts_paper, smc_paper


@pytest.fixture(scope="module")
def runs(plant, designs):
    ts, sm = designs
    kw = dict(duration=DURATION, dt=DT, record_every=1, max_speed=LOW_MAX_SPEED)
    return {
        "ts": pb.simulate(plant, ts, **kw),
        "sm": pb.simulate(plant, sm, **kw),
        "ts_d": pb.simulate(plant, ts, disturbance=PULSES, **kw),
        "sm_d": pb.simulate(plant, sm, disturbance=PULSES, **kw),
    }


def _main_axes(fig: Figure):
    return [ax for ax in fig.axes if ax.get_title().startswith(("(a)", "(b)"))]


def _data_lines(ax):
    """Lines carrying data (not axvline/axhline helpers, whose data are 2 points)."""
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 2]


def _line(ax, label_part: str) -> Line2D:
    found = [ln for ln in ax.get_lines() if label_part in str(ln.get_label())]
    assert found, f"no line labelled like {label_part!r} in {[ln.get_label() for ln in ax.get_lines()]}"
    return found[0]


def _has_vline_at(ax, x: float) -> bool:
    for ln in ax.get_lines():
        xd = np.asarray(ln.get_xdata(), dtype=float)
        if xd.size == 2 and np.allclose(xd, x):
            return True
    return False


def _texts(fig: Figure) -> str:
    return "\n".join(t.get_text() for ax in fig.axes for t in ax.texts)


def _assert_shows(line: Line2D, t: np.ndarray, y: np.ndarray):
    """The plotted curve is a subset of the samples with the same extremes (thinned or not)."""
    xd, yd = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    idx = np.searchsorted(t, xd)
    assert np.all(idx < t.size) and np.allclose(t[idx], xd)
    assert np.allclose(y[idx], yd)
    assert math.isclose(yd.max(), y.max()) and math.isclose(yd.min(), y.min())


# -- envelope ---------------------------------------------------------------------------------
def test_envelope_keeps_every_bin_extreme_and_time_order():
    rng = np.random.default_rng(3)
    t = np.arange(100_003) * 1e-3
    y = rng.standard_normal(t.size)
    tt, yy = envelope(t, y, max_points=1000)
    assert tt.size <= 1000 + 4
    assert np.all(np.diff(tt) > 0)
    assert yy.max() == y.max() and yy.min() == y.min()
    # every bin of the (independent) partition keeps its own min and max
    size = t.size // 500
    for b in range(0, 500, 37):
        seg = y[b * size:(b + 1) * size]
        inbin = yy[(tt >= t[b * size]) & (tt <= t[(b + 1) * size - 1])]
        assert seg.max() in inbin and seg.min() in inbin


def test_envelope_returns_short_curves_unchanged_and_rejects_bad_input():
    t = np.linspace(0, 1, 50)
    tt, yy = envelope(t, np.sin(t), max_points=100)
    assert np.array_equal(tt, t) and np.array_equal(yy, np.sin(t))
    with pytest.raises(pb.PendubotError):
        envelope(t, t[:-1])


# -- figures ----------------------------------------------------------------------------------
def test_fig2_draws_the_paper_triangles_in_degrees(designs):
    ts, _ = designs
    fig = fig2_memberships(ts)
    (ax,) = fig.axes
    lines = _data_lines(ax)
    assert len(lines) == 5 and "deg" in ax.get_xlabel()
    a = [-15, 20, 55, 90, 125, 160, 195]  # section III-A, step 2 [deg]
    for i, ln in enumerate(lines):
        q = np.asarray(ln.get_xdata(), float)
        expected = np.interp(q, a[i:i + 3], [0.0, 1.0, 0.0], left=0.0, right=0.0)
        assert np.allclose(ln.get_ydata(), expected, atol=1e-12)
    assert ax.get_legend() is not None


def test_fig5_panels_show_q2_and_the_reference(runs):
    fig = fig5_tracking(runs["ts"], runs["sm"])
    axes = _main_axes(fig)
    assert [ax.get_title()[:3] for ax in axes] == ["(a)", "(b)"]
    for ax, r in zip(axes, (runs["ts"], runs["sm"])):
        _assert_shows(_line(ax, "q_2"), r.t, r.q2)
        _assert_shows(_line(ax, "y_{ref}"), r.t, r.y_ref)
        assert "[s]" in ax.get_xlabel() and "[rad]" in ax.get_ylabel()
        assert ax.get_legend() is not None
        assert ax.get_xlim() == pytest.approx((0.0, DURATION))


def test_a_diverged_run_is_plotted_up_to_its_end_and_marked(runs):
    sm = runs["sm"]
    assert sm.status == "diverged" and sm.diverged_at < DURATION  # the scenario of this test
    assert runs["ts"].ok
    for fn in (fig5_tracking, fig6_error, fig7_control, fig_q1):
        fig = fn(runs["ts"], sm)
        ax_a, ax_b = _main_axes(fig)
        assert _has_vline_at(ax_b, sm.diverged_at) and not _has_vline_at(ax_a, sm.diverged_at)
        assert ax_b.get_xlim() == pytest.approx((0.0, DURATION))  # axis not cut at divergence
        assert f"diverged at t = {sm.diverged_at:.3f} s" in "\n".join(t.get_text() for t in ax_b.texts)
        assert "diverged" not in "\n".join(t.get_text() for t in ax_a.texts)


def test_fig6_plots_the_error_and_states_the_run_metrics(runs):
    fig = fig6_error(runs["ts"], runs["sm"])
    for ax, r in zip(_main_axes(fig), (runs["ts"], runs["sm"])):
        (ln,) = _data_lines(ax)
        _assert_shows(ln, r.t, r.q2 - r.y_ref)
        text = "\n".join(t.get_text() for t in ax.texts)
        assert f"mean |e| = {r.metrics()['mean_abs_error']:.3g} rad" in text


def test_fig7_plots_u_with_zero_order_hold_zooms(runs):
    fig = fig7_control(runs["ts"], runs["sm"])
    for ax, r in zip(_main_axes(fig), (runs["ts"], runs["sm"])):
        (ln,) = _data_lines(ax)
        _assert_shows(ln, r.t, r.u)
        assert "[N m]" in ax.get_ylabel()
        (inset,) = ax.child_axes
        (step,) = inset.get_lines()
        assert step.get_drawstyle() == "steps-post"
        t0, t1 = inset.get_xlim()
        sel = (r.t >= t0) & (r.t <= t1)
        assert np.array_equal(step.get_ydata(), r.u[sel])  # every recorded sample, unthinned
    # the sliding-mode zoom is 1 ms: 20 steps of 5e-5 s, switching between two levels
    sm_inset = _main_axes(fig)[1].child_axes[0]
    u = np.asarray(sm_inset.get_lines()[0].get_ydata())
    assert u.size == 21 and np.ptp(u) > 1.0


def test_fig7_uses_a_symlog_axis_only_above_the_threshold(runs):
    ts, sm = runs["ts"], runs["sm"]
    peaks = [float(np.max(np.abs(r.u))) for r in (ts, sm)]
    assert peaks[0] != peaks[1]
    fig = fig7_control(ts, sm, symlog_above=0.5 * sum(peaks))  # between the two peaks
    scales = [ax.get_yscale() for ax in _main_axes(fig)]
    big = int(np.argmax(peaks))
    assert scales[big] == "symlog" and "symlog" in _main_axes(fig)[big].get_ylabel()
    assert scales[1 - big] == "linear"


def test_fig8_marks_the_pulses_and_shows_their_effect(runs):
    fig = fig8_disturbance(runs["ts_d"], runs["sm_d"], ts_nominal=runs["ts"], sm_nominal=runs["sm"])
    assert len(fig.axes) == 4
    ax_a, ax_b = _main_axes(fig)
    for ax, r in ((ax_a, runs["ts_d"]), (ax_b, runs["sm_d"])):
        _assert_shows(_line(ax, "q_2"), r.t, r.q2)
        assert any(p.get_label() == "torque pulse" for p in ax.patches)  # in the legend
        orange = to_rgb(COLORS["pulse"])
        spans = [p for p in ax.patches if np.allclose(p.get_facecolor()[:3], orange)]
        assert len(spans) == len(PULSES.pulses)  # one band per pulse inside the run
    # the delta panel under (a) is q2(disturbed) - q2(nominal), computed here directly
    d_ax = fig.axes[1]
    (ln,) = _data_lines(d_ax)
    td, nom = runs["ts_d"], runs["ts"]
    assert np.array_equal(td.t, nom.t)
    _assert_shows(ln, td.t, td.q2 - nom.q2)
    assert np.max(np.abs(td.q2 - nom.q2)) > 0  # the pulses do move q2


def test_fig8_without_nominal_runs_has_two_panels(runs):
    fig = fig8_disturbance(runs["ts_d"], runs["sm_d"])
    assert len(fig.axes) == 2 and len(_main_axes(fig)) == 2


def test_fig_q1_shows_q1_and_the_absolute_angle(runs):
    fig = fig_q1(runs["ts"], runs["sm"])
    for ax, r in zip(_main_axes(fig), (runs["ts"], runs["sm"])):
        _assert_shows(_line(ax, "q_1$ (link 1)"), r.t, r.x[:, 0])
        _assert_shows(_line(ax, "q_1 + q_2"), r.t, r.x[:, 0] + r.x[:, 1])
        assert any(np.allclose(ln.get_ydata(), math.pi / 2) for ln in ax.get_lines()
                   if len(ln.get_ydata()) == 2)


def test_figures_refuse_non_results(runs):
    with pytest.raises(pb.PendubotError):
        fig5_tracking(runs["ts"], "not a result")


def _png_size(path):
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_save_figure_writes_a_png_at_high_dpi_without_leftovers(tmp_path, runs):
    fig = fig5_tracking(runs["ts"], runs["sm"])
    out = save_figure(fig, tmp_path / "f.png", dpi=150)
    w, h = _png_size(out)
    assert w == round(fig.get_figwidth() * 150) and h == round(fig.get_figheight() * 150)
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
    with pytest.raises(pb.PendubotError):
        save_figure(fig, tmp_path / "g.png", dpi=72)
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]


# -- reproduce --------------------------------------------------------------------------------
def _table_rows(report: str) -> dict[str, dict[str, str]]:
    lines = [ln for ln in report.splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = {}
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        rows[cells[0].strip("`")] = dict(zip(header, cells))
    return rows


COLUMNS = {  # table header -> metric
    "mean abs e [rad]": "mean_abs_error",
    "RMS e [rad]": "rms_error",
    "max abs e [rad]": "max_abs_error",
    "max abs tau [N m]": "max_abs_tau",
    "chattering [N m/s]": "chattering",
    "q1 min [rad]": "q1_min",
    "q1 max [rad]": "q1_max",
}


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    extra = ReportSection("Later work", "A section appended by a caller.",
                          figures=(("extra.png", Figure(figsize=(2, 2))),))
    path = reproduce(out, duration=DURATION, dt=DT, max_speed=LOW_MAX_SPEED, disturbance=PULSES,
                     extra_sections=[extra], beyond=False)
    return out, path


def test_reproduce_keeps_the_paper_defaults():
    sig = inspect.signature(reproduce)
    assert sig.parameters["duration"].default == 20.0
    assert sig.parameters["dt"].default == 5e-5
    assert sig.parameters["method"].default == "euler"


def test_reproduce_writes_every_file_and_no_staging_leftovers(reproduced):
    out, path = reproduced
    assert path == out / "report.md"
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([*FIGURE_FILES, "extra.png", "metrics.json", "report.md"])
    for name in [*FIGURE_FILES, "extra.png"]:
        w, _ = _png_size(out / name)
        assert w >= 150 * 2  # dpi >= 150 on figures >= 2 in wide
    report = path.read_text()
    for name in FIGURE_FILES:
        assert f"]({name})" in report  # embedded with relative links


def test_report_table_prints_the_runs_metrics(reproduced, plant, designs):
    out, path = reproduced
    ts, sm = designs
    rows = _table_rows(path.read_text())
    doc = json.loads((out / "metrics.json").read_text())
    kw = dict(duration=DURATION, dt=DT, max_speed=LOW_MAX_SPEED, record_every=50)
    independent = {
        "ts_nominal": pb.simulate(plant, ts, **kw),
        "smc_nominal": pb.simulate(plant, sm, **kw),
        "ts_disturbed": pb.simulate(plant, ts, disturbance=PULSES, **kw),
        "smc_disturbed": pb.simulate(plant, sm, disturbance=PULSES, **kw),
    }
    assert set(rows) == set(independent)
    for key, res in independent.items():
        m = res.metrics()
        row = rows[key]
        for col, name in COLUMNS.items():
            assert float(row[col]) == pytest.approx(m[name], rel=6e-4), (key, col)
            assert doc["runs"][key]["metrics"][name] == pytest.approx(m[name], rel=1e-12)
        assert row["status"] == m["status"]
        if m["diverged_at"] is None:
            assert row["diverged at [s]"] == "-"
        else:
            assert float(row["diverged at [s]"]) == pytest.approx(m["diverged_at"], rel=6e-4)


def test_report_shows_the_diverged_run_as_diverged(reproduced):
    _, path = reproduced
    report = path.read_text()
    rows = _table_rows(report)
    assert rows["smc_nominal"]["status"] == "diverged"
    assert rows["ts_nominal"]["status"] == "ok"
    td = rows["smc_nominal"]["diverged at [s]"]
    assert re.search(r"the run \*\*diverged\*\*", report)
    assert f"until t = {td} s" in report  # the text quotes the same divergence time
    assert rows["ts_nominal"]["paper: average error"] == "0.13"
    assert rows["smc_nominal"]["paper: average error"] == "0.02"


def test_report_states_the_scenario_and_appends_extra_sections(reproduced):
    _, path = reproduced
    report = path.read_text()
    assert f"dt = {DT:g} s" in report and "euler" in report
    assert "Q = diag(100, 100, 1, 1), R = 1" in report  # our LQR weights, said to be our choice
    for k in (1, 2, 3, 4):
        assert f"correction {k}" in report
    head, tail = report.split(EXTRA_SECTIONS_MARKER)
    assert "## Later work" in tail and "](extra.png)" in tail and "## Later work" not in head


def test_reproduce_refuses_bad_input_and_leaves_nothing(tmp_path):
    with pytest.raises(pb.PendubotError):
        reproduce(tmp_path / "a", duration=-1.0)
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(pb.PendubotError):
        reproduce(target, duration=DURATION)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


# -- Disturbance.paper() ----------------------------------------------------------------------
def test_paper_disturbance_is_visible_for_ts_which_recovers_and_within_the_smc_bound(plant, designs):
    ts, sm = designs
    d = pb.Disturbance.paper()
    (p1, p2) = d.pulses
    assert (p1.start, p2.start) == (4.0, 8.0) and p1.amplitude == -p2.amplitude
    # matched disturbance inside the sliding condition |d| < |rho| (correction 4)
    assert abs(p1.amplitude) < abs(sm.rho)
    kw = dict(duration=10.5, dt=DT, record_every=20)
    nom = pb.simulate(plant, ts, **kw)
    dis = pb.simulate(plant, ts, disturbance=d, **kw)
    assert nom.ok and dis.ok
    dq = np.abs(dis.q2 - nom.q2)
    amp = ts.reference.amplitude
    for p in d.pulses:
        window = (nom.t >= p.start) & (nom.t < p.start + 2.0)
        peak = dq[window].max()
        assert peak > 0.03 * amp  # visible against the reference in Fig. 8
        late = (nom.t >= p.start + 1.75) & (nom.t < p.start + 2.0)
        assert dq[late].mean() < 0.1 * peak  # recovered within 2 s


def test_reproduce_beyond_the_paper_adds_its_sections_and_figures(tmp_path):
    from pendubot.control import CONTROLLERS

    path = reproduce(tmp_path, duration=0.4, dt=1e-3)
    text = path.read_text()
    for title in ("zero dynamics", "Controller comparison", "Robustness scores",
                  "Which controller to pick", "From hanging to tracking"):
        assert title in text
    for name in CONTROLLERS.names("tracking"):  # every tracking controller side by side
        assert f"| {name} " in text or f" {name} |" in text
    for name in ("internal_dynamics.png", "compare_nominal.png", "robustness_scores.png",
                 "hanging_modes.png", "hanging_phase.png", "hanging_tracking.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
