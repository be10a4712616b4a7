"""The swing-up supervisor: the catch and release rule, the region-of-attraction estimate, the
hand-off ramp, and the whole experiment from hanging on Table 1 with 5 N m."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis.metrics import balanced_at
from pendubot.cli.main import main
from pendubot.control import CONTROLLERS, make_controller
from pendubot.control.energy_swingup import energy_swingup_law
from pendubot.control.exact import exact_law
from pendubot.control.sliding_mode_regulator import smr_law
from pendubot.control.supervisor import (balance_law, ramp, supervisor_exact_law,
                                         supervisor_law, supervisor_smr_law)
from pendubot.model.kernels import angle_trig

UP = np.array([math.pi / 2, 0.0, 0.0, 0.0])
LIMIT = pb.Imperfections(torque_limit=5.0)


@pytest.fixture(scope="module")
def plant():
    return pb.Pendubot()


@pytest.fixture(scope="module")
def sup(plant):
    return pb.SwingUpSupervisor.design(plant)


def _law(sup, x, z):
    x = np.asarray(x, dtype=float)
    return supervisor_law(sup.law_params(), 0.0, x, angle_trig(x[0], x[1]), np.zeros(3), z, 0.0)


def _at_level(sup, direction, level):
    """The upright plus ``direction`` scaled to ``e^T P e = level``."""
    d = np.asarray(direction, dtype=float)
    return UP + d * math.sqrt(level / float(d @ sup.P @ d))


def test_catch_inside_rho_in_release_above_rho_out_and_hold_in_between(sup):
    d = np.array([0.3, -0.2, 1.0, 0.5])
    inside = _at_level(sup, d, 0.5 * sup.rho_in)
    between = _at_level(sup, d, 0.5 * (sup.rho_in + sup.rho_out))
    outside = _at_level(sup, d, 1.5 * sup.rho_out)
    e = inside - UP

    z = np.zeros(4)  # swinging up, inside the catch level: balance, u = sat(-K e)
    u = _law(sup, inside, z)
    assert z[0] == 1.0
    assert u == pytest.approx(float(np.clip(-sup.K @ e, -sup.u_max, sup.u_max)), rel=1e-12)
    for mode in (0.0, 1.0):  # between the levels the mode is kept
        z = np.array([mode, 0.0, 0.0, 0.0])
        _law(sup, between, z)
        assert z[0] == mode
    z = np.array([1.0, 0.0, 0.0, 0.0])  # balancing, beyond the release level: swing-up again
    u = _law(sup, outside, z)
    assert z[0] == 0.0
    energy = energy_swingup_law(sup.law_params(), 0.0, outside, angle_trig(*outside[:2]),
                                np.zeros(3), np.zeros(4), 0.0)
    assert u == pytest.approx(float(np.clip(energy, -sup.u_max, sup.u_max)), rel=1e-12)


def test_states_on_the_catch_level_balance_under_the_torque_limit(plant, sup):
    """The attraction estimate (a sampled one) holds for most directions it was not computed
    from, and fails for many at four times the level."""
    rng = np.random.default_rng(123)
    dirs = rng.standard_normal((64, 4))
    lqr = pb.StateFeedback(sup.K, tuple(UP))

    def share(level):
        x0 = np.array([_at_level(sup, d, level) for d in dirs])
        b = pb.simulate_batch(plant, lqr, duration=3.0, dt=1e-3, x0=x0, imperfections=LIMIT,
                              record_every=3000)
        final = b.trajectories[np.arange(len(dirs)), b.n_rec - 1, 1:5]
        return np.mean(np.all(np.abs(final - UP) < 0.05, axis=1))

    assert share(sup.rho_in) >= 0.95
    assert share(4.0 * sup.rho_in) < 0.9


def test_the_estimate_runs_the_saturated_lqr_the_balance_mode_applies(plant, sup):
    """The law the attraction estimate simulates (the supervisor held in balance) gives the
    saturated state feedback's runs bit for bit, from far enough out that the torque limit
    and the angle wrap act, and never leaves its balance mode."""
    rng = np.random.default_rng(7)
    x0 = np.array([_at_level(sup, d, 2.0 * sup.rho_out) for d in rng.standard_normal((16, 4))])
    x0[0, 0] += 2.0 * math.pi  # a whole turn away: the same run once wrapped
    runs = [pb.simulate_batch(plant, law, duration=1.0, dt=1e-3, x0=x0, imperfections=LIMIT,
                              record_every=1)
            for law in (balance_law(sup.K, sup.P, sup.u_max), pb.StateFeedback(sup.K, tuple(UP)))]
    held, lqr = (r.trajectories for r in runs)
    cmd = 5  # the recorded command: saturated in the law, by the actuator for the LQR
    rest = [c for c in range(held.shape[2]) if c != cmd]
    assert np.array_equal(held[:, :, rest], lqr[:, :, rest], equal_nan=True)
    assert np.array_equal(held[:, :, cmd], np.clip(lqr[:, :, cmd], -sup.u_max, sup.u_max),
                          equal_nan=True)
    assert np.max(np.abs(lqr[:, :, cmd])) > sup.u_max  # the limit acted
    z = np.array([1.0, 0.0, 0.0, 0.0])
    theta = balance_law(sup.K, sup.P, sup.u_max).theta
    supervisor_law(theta, 0.0, x0[1], angle_trig(*x0[1, :2]), np.zeros(3), z, 0.0)
    assert z[0] == 1.0  # far beyond rho_out, still balancing


def test_ramp_is_a_smooth_step_from_zero_to_one():
    assert ramp(-1.0) == 0.0 and ramp(0.0) == 0.0 and ramp(1.0) == 1.0 and ramp(2.0) == 1.0
    assert ramp(0.5) == 0.5
    h = 1e-6
    assert abs(ramp(h) - ramp(0.0)) / h < 1e-5  # zero slope at both ends
    assert abs(ramp(1.0) - ramp(1.0 - h)) / h < 1e-5
    s = np.linspace(0.0, 1.0, 101)
    assert np.all(np.diff([ramp(v) for v in s]) >= 0.0)


def test_from_hanging_on_table1_it_swings_up_and_stays_balanced_with_5_nm(plant, sup):
    res = pb.simulate(plant, sup, duration=10.0, x0="hanging", imperfections=LIMIT,
                      record_every=20)
    assert res.status == "ok"
    t_bal = balanced_at(res.t, res.x[:, 0], res.x[:, 1])
    assert t_bal < 6.0  # measured 2.27 s (docs/swingup.md)
    assert np.max(np.abs(res.tau)) <= 5.0


def test_then_ts_hands_over_after_the_hold_without_a_kick_and_tracks(plant):
    sup = pb.SwingUpSupervisor.design(plant, then="ts")
    res = pb.simulate(plant, sup, duration=25.0, x0="hanging", imperfections=LIMIT,
                      record_every=20)
    assert res.status == "ok"
    t = res.t
    q2 = np.mod(res.x[:, 1] + math.pi, 2 * math.pi) - math.pi  # the turns the swing-up made
    t_bal = balanced_at(t, res.x[:, 0], res.x[:, 1])
    assert math.isinf(t_bal)  # tracking: q2 leaves the balance band, as it must
    late = t >= 15.0
    assert np.mean(np.abs(q2[late] - res.y_ref[late])) < 0.1  # TS's accuracy, measured 0.069
    assert np.max(np.abs(res.u)) <= 5.0
    # the hand-off and the ramp (balanced at about 2.5 s, hold 1 s, ramp 3 s): no kick, the
    # command stays off the limit
    after = (t > 3.0) & (t < 7.0)
    assert np.max(np.abs(res.u[after])) < 5.0


@pytest.fixture(scope="module", params=["smr", "exact"])
def bridged(request, plant):
    return pb.SwingUpSupervisor.design(plant, then=request.param)


def test_the_bridge_hands_over_to_smr_or_exact_after_the_ramp_and_bridge_time(bridged):
    """The fourth mode: from the TS bridge (z[0] = 2, entered at z[2]) to the final law at
    ramp_time + bridge_time after the hand-off, the final law's command on the state with its
    turns removed, saturated."""
    law = {"smr": (supervisor_smr_law, smr_law), "exact": (supervisor_exact_law, exact_law)}
    sup_law, final = law[bridged.then]
    assert bridged.law_functions()[0] is sup_law and bridged.bridge is not None
    theta = bridged.law_params()
    t_track = 4.0
    t_switch = t_track + bridged.ramp_time + bridged.bridge_time
    x = np.array([math.pi / 2 + 0.3 + 2 * math.pi, 0.2 - 2 * math.pi, 0.5, -0.4])
    x_r = np.array([math.pi / 2 + 0.3, 0.2, 0.5, -0.4])
    w = bridged.reference.w(t_switch)
    z = np.array([2.0, 1.0, t_track, 0.0])
    sup_law(theta, t_switch - 1e-3, x, angle_trig(x[0], x[1]), w, z, 0.0)
    assert z[0] == 2.0  # still the bridge
    u = sup_law(theta, t_switch, x, angle_trig(x[0], x[1]), w, z, 0.0)
    assert z[0] == 3.0
    z_final = np.zeros(4)
    u_final = final(bridged.tracker.law_params(), t_switch, x_r, angle_trig(x_r[0], x_r[1]), w,
                    z_final[3:], 0.0)
    assert u == pytest.approx(float(np.clip(u_final, -5.0, 5.0)), rel=1e-12, abs=1e-12)
    assert bridged.tracker.NAME == bridged.then
    assert bridged.bridge.reference is bridged.tracker.reference


def test_zero_gains_in_balance_command_nothing_and_compile_the_loop_of_the_laws_designs(
        plant, sup, bridged):
    # zero gains held in balance: u = 0 and the mode kept; its run and the design's own use
    # one compiled signature of the law's loop (what compiling ahead with it relies on)
    from pendubot.simulation.loops import loops_for

    for design in (sup, bridged):
        law = design.law_functions()[0]
        zero = balance_law(np.zeros(4), np.zeros((4, 4)), 0.0, law)
        res = pb.simulate(plant, zero, duration=1e-3, imperfections=LIMIT)
        assert res.status == "ok" and np.all(res.u == 0.0) and np.all(res.tau == 0.0)
        pb.simulate(plant, design, duration=1e-3, imperfections=LIMIT)
        assert len(loops_for(law).advance.signatures) == 1, design.then


def test_then_smr_or_exact_from_hanging_tracks_within_0_01_rad_with_5_nm(plant, bridged):
    """The whole experiment (issue: hanging -> swing-up -> catch -> track for 20 s after the
    hand-off, the mean |q2 - y_ref| over its last 10 s at most 0.01 rad, |tau| <= 5 N m)."""
    res = pb.simulate(plant, bridged, duration=25.0, x0="hanging", imperfections=LIMIT,
                      record_every=20)
    assert res.status == "ok"
    t = res.t
    e = np.mod(res.x[:, 1] - res.y_ref + math.pi, 2 * math.pi) - math.pi  # turns removed
    # the hand-off at 2.42 s (caught at 1.42 s, hold 1 s): the last 10 s of the 20 after it
    last = (t >= 12.42) & (t < 22.42)
    assert np.mean(np.abs(e[last])) <= 0.01  # measured 8.7e-6 (smr) and 1.1e-5 rad (exact)
    assert np.max(np.abs(res.tau)) <= 5.0
    # no kick at the hand-off nor at the hand-over from the bridge (at 7.42 s): the command
    # stays far from the limit from the hand-off on (measured max 1.85 and 1.74 N m)
    assert np.max(np.abs(res.u[t > 2.5])) < 3.0


def test_simulate_summarises_a_swingup_run_by_its_modes_and_late_error(tmp_path, capsys):
    code = main(["simulate", "--controller", "swingup", "--then", "smr", "--x0", "hanging",
                 "--torque-limit", "5", "--duration", "20", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0
    modes = next(ln for ln in out.splitlines() if ln.strip().startswith("modes"))
    assert [part.split()[0] for part in modes.split(None, 1)[1].split("; ")] == [
        "swingup", "balance", "track", "final"]
    late = next(ln for ln in out.splitlines() if "over the last 10 s" in ln)
    assert float(late.split()[2]) <= 0.01  # turns removed; the run's own mean counts them


def test_registry_keeps_tracking_and_swingup_apart():
    assert "swingup" in CONTROLLERS
    assert CONTROLLERS.names("swingup") == ("swingup",)
    assert "swingup" not in CONTROLLERS.names("tracking")
    assert {"ts", "smc", "smr", "exact"} <= set(CONTROLLERS.names("tracking"))


@pytest.mark.parametrize("argv, words", [
    (["--controller", "swingup", "--then", "smc"], "cannot follow"),
    (["--controller", "swingup", "--then", "nosuch"], "not a controller"),
    (["--controller", "ts", "--swingup", "energy"], "--swingup"),
    (["--controller", "ts", "--then", "ts"], "no option"),
])
def test_bad_swingup_options_are_one_line_exit_2(argv, words, tmp_path, capsys):
    code = main(["simulate", *argv, "--x0", "hanging", "--duration", "0.1",
                 "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kw, words", [({"margin": 0.0}, "margin"),
                                       ({"hysteresis": 1.0}, "hysteresis"),
                                       ({"u_max": -1.0}, "u_max")])
def test_bad_designs_are_one_error(plant, kw, words):
    with pytest.raises(pb.PendubotError, match=words):
        pb.SwingUpSupervisor.design(plant, **kw)


def test_balanced_at_is_the_start_of_the_last_balanced_stretch():
    t = np.arange(6.0)
    q1 = np.array([-1.5, 1.0, 1.56, 1.6, 1.57 + 2 * math.pi, 1.57])
    q2 = np.array([0.0, 0.0, 0.0, 0.3, 0.01, -0.01])
    assert balanced_at(t, q1, q2) == 4.0  # whole turns count as upright
    assert math.isinf(balanced_at(t, q1, np.r_[q2[:-1], 0.2]))
    assert balanced_at(t[:1], [math.pi / 2], [0.0]) == 0.0
    with pytest.raises(pb.PendubotError):
        balanced_at(t, q1[:3], q2)


# -- the soft start of a tracking controller (the supervisor from its track mode) -------------
@pytest.mark.parametrize("name", ["ts", "smr", "exact"])
def test_soft_start_removes_the_start_up_kick_and_keeps_the_late_accuracy(plant, name):
    """From rest at the upright, the paper's 20 s: the soft start's torque stays far inside
    the robustness rule's 10 N m (the plain designs start with 8.0, 7.7 and 20.4 N m), and
    its second-half error is the plain design's."""
    plain = make_controller(name, plant)
    soft = make_controller(name, plant, soft_start=True)
    assert isinstance(soft, pb.SwingUpSupervisor) and soft.start == "track"
    assert soft.tracker is plain or soft.tracker.NAME == name
    assert soft.initial_law_state()[0] == 2.0  # tracking from t = 0
    r0, r1 = pb.simulate(plant, plain), pb.simulate(plant, soft)
    m0, m1 = r0.metrics(), r1.metrics()
    assert r1.status == "ok"
    assert m1["max_abs_tau"] < 2.0  # measured 1.75 N m for all three
    assert m1["mean_abs_error_second_half"] == pytest.approx(
        m0["mean_abs_error_second_half"], rel=1e-6, abs=1e-9)


def test_soft_start_refuses_a_controller_without_one():
    with pytest.raises(pb.PendubotError, match="no soft start"):
        make_controller("smc", soft_start=True)
    with pytest.raises(pb.PendubotError, match="soft start is built for"):
        pb.SwingUpSupervisor.soft_start(pb.SlidingModeController.paper())
    with pytest.raises(pb.PendubotError, match="start must be one of"):
        pb.SwingUpSupervisor.design(start="final")
