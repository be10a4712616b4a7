"""The transition onto the exact regulator's orbit (pendubot.control.transition): the
trajectory's constraints, the law against a NumPy evaluation of its table and the regulator,
and the start from rest with elbow friction that the regulator alone does not survive."""

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.control import make_controller
from pendubot.control.exact import ExactRegulator
from pendubot.control.trajopt import DEFECT_TOL
from pendubot.control.transition import TRANSITION_U_MAX, OrbitTransition

FRICTION = (0.0, 0.03)  # N m s/rad: from rest, the regulator alone diverges here


@pytest.fixture(scope="module")
def regulator():
    return ExactRegulator.paper(pb.Pendubot(), friction=FRICTION, R=100.0)


@pytest.fixture(scope="module")
def transition(regulator):
    return OrbitTransition.design(regulator)


def test_transition_joins_rest_to_the_orbit_along_eq_2_with_the_friction(regulator, transition):
    tr = transition
    assert tr.duration == pytest.approx(regulator.orbit.period)  # psi(T) = psi(0) = 0
    np.testing.assert_allclose(tr.X[0], [math.pi / 2, 0.0, 0.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(tr.X[-1], regulator.steady_state(np.array(tr.duration))[0],
                               atol=1e-8)
    plant = pb.Pendubot()
    F = np.array([plant.dynamics(x, u, FRICTION) for x, u in zip(tr.X, tr.U)])
    h = np.diff(tr.t)[:, None]
    defects = tr.X[1:] - tr.X[:-1] - 0.5 * h * (F[1:] + F[:-1])  # the trapezoidal rule
    assert np.max(np.abs(defects)) <= DEFECT_TOL
    assert np.max(np.abs(tr.U)) <= TRANSITION_U_MAX + 1e-9


def test_transition_law_is_the_tracker_then_the_regulator(regulator, transition):
    tr = transition
    x = np.array([1.6, 0.05, -0.3, 0.4])
    for t in (0.0, 0.7305, 2.5, tr.duration - 1e-3):
        row = np.array([np.interp(t, np.arange(tr.table.shape[0]) * tr.table_dt,
                                  tr.table[:, j]) for j in range(9)])
        expected = row[4] - row[5:] @ (x - row[:4])
        assert tr.control(t, x) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    for t in (tr.duration, 7.3):
        assert tr.control(t, x) == regulator.control(t, x)  # the same bits


def test_transition_starts_from_rest_with_elbow_friction_the_regulator_alone_does_not(
        regulator, transition):
    plant = pb.Pendubot()
    imp = pb.Imperfections(viscous_friction=FRICTION, controller_rate=1000.0)
    assert pb.simulate(plant, regulator, duration=20.0, imperfections=imp).status == "diverged"
    r = pb.simulate(plant, transition, duration=20.0, imperfections=imp)
    assert r.status == "ok" and r.metrics()["mean_abs_error_second_half"] < 1e-3
    assert np.max(np.abs(r.tau)) < 10.0  # no start-up kick: the robustness rule's bound


def test_make_controller_builds_the_transition_for_exact_only():
    c = make_controller("exact", R=100.0, transition=True)
    assert isinstance(c, OrbitTransition) and c.regulator.lqr_R == 100.0
    with pytest.raises(pb.PendubotError, match="no transition"):
        make_controller("ts", transition=True)
    with pytest.raises(pb.PendubotError, match="choose one"):
        make_controller("exact", transition=True, soft_start=True)
    with pytest.raises(pb.PendubotError, match="True or False"):
        make_controller("exact", transition="yes")


def test_transition_refuses_bad_settings(regulator):
    with pytest.raises(pb.PendubotError, match="periods"):
        OrbitTransition.design(regulator, periods=0)
    with pytest.raises(pb.PendubotError, match="knots_per_second"):
        OrbitTransition.design(regulator, knots_per_second=-1.0)
    with pytest.raises(pb.PendubotError, match="exact regulator"):
        OrbitTransition.design(make_controller("ts"))


def test_a_batch_of_transitions_equals_single_runs_bit_for_bit(transition):
    """Across the hand-over at ``T``: the batch (lane by lane in packs: no lane law) gives the
    single runs' bits."""
    plant = pb.Pendubot()
    imp = pb.Imperfections(viscous_friction=FRICTION, controller_rate=1000.0)
    x0 = np.array([[math.pi / 2, 0.0, 0.0, 0.0], [math.pi / 2 + 0.01, -0.02, 0.0, 0.1]])
    batch = pb.simulate_batch(plant, transition, duration=6.0, x0=x0, imperfections=imp)
    for i in range(2):
        r = pb.simulate(plant, transition, duration=6.0, x0=x0[i], imperfections=imp)
        assert batch.metrics["mean_abs_error"][i] == r.metrics()["mean_abs_error"]
        assert batch.metrics["max_abs_tau"][i] == r.metrics()["max_abs_tau"]


def test_transition_onto_a_regulator_with_an_internal_model_hands_it_a_zero_state():
    """Onto ``exact_im_law``: its internal model starts at ``T`` from zero (the law state is
    untouched before), and the run from rest tracks."""
    reg = ExactRegulator.paper(pb.Pendubot(), R=1000.0, internal_model=100.0)
    tr = OrbitTransition.design(reg)
    x = np.array(reg.steady_state(np.array(7.3))[0])
    z = np.zeros(4)
    tr.control(2.0, x, z=z, h=1e-3)
    assert not np.any(z)  # the tracker leaves the internal model's state alone
    z_reg = np.zeros(4)
    assert tr.control(7.3, x, z=z, h=1e-3) == reg.control(7.3, x, z=z_reg, h=1e-3)
    assert np.array_equal(z, z_reg) and np.any(z)
    r = pb.simulate(pb.Pendubot(), tr, duration=20.0,
                    imperfections=pb.Imperfections(controller_rate=1000.0))
    assert r.status == "ok" and r.metrics()["mean_abs_error_second_half"] < 0.02
    assert np.max(np.abs(r.tau)) < 10.0
