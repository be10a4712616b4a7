"""The trajectory-optimised swing-up: its collocation, its tracker, its files, the supervisor."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis import leaderboard as lb
from pendubot.analysis.metrics import balanced_at
from pendubot.control import SwingUpSupervisor
from pendubot.control import trajopt as to
from pendubot.model import named_state

U_MAX = 5.0


@pytest.fixture(scope="module")
def table1_traj(tmp_path_factory) -> to.SwingUpTrajectory:
    return to.optimize_swingup(pb.Pendubot(), U_MAX, durations=(1.5,), knots=41,
                               cache=tmp_path_factory.mktemp("traj"))


def _fd(fun, z, eps=1e-6):
    z = np.array(z, dtype=float)
    cols = []
    for i in range(z.size):
        hi, lo = z.copy(), z.copy()
        hi[i] += eps
        lo[i] -= eps
        cols.append((np.asarray(fun(hi)) - np.asarray(fun(lo))) / (2 * eps))
    return np.array(cols).T


def _random_z(n: int, rng) -> np.ndarray:
    X = rng.normal(size=(n, 4))
    X[:, 0] += np.linspace(-math.pi / 2, math.pi / 2, n)
    U = rng.normal(size=n)
    return np.concatenate([X.ravel(), U, [2.0]])


def test_collocation_objective_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    plant = lb.leaderboard_plant("v1")  # with l2: the swing-up time criterion counts
    prob = to._Collocation(plant, lb.trajectory_cost("v1"), 9, 0.1, to._HANGING)
    z = _random_z(9, rng)
    z[4 * 9:5 * 9] += 0.5  # keep |dq1 u| and |u| off the smoothing's kink
    _, grad = prob.objective(z)
    fd = _fd(lambda v: prob.objective(v)[0], z)
    assert np.allclose(grad, fd, rtol=1e-4, atol=1e-6)


def test_collocation_defect_jacobian_matches_finite_differences():
    rng = np.random.default_rng(1)
    prob = to._Collocation(pb.Pendubot(), to.effort_cost, 7, 0.05, to._HANGING)
    z = _random_z(7, rng)
    assert np.allclose(prob.defects_jac(z), _fd(prob.defects, z), rtol=1e-5, atol=1e-6)


def test_up_time_is_the_last_rise_above_the_leaderboard_height():
    params = lb.leaderboard_params("v1")
    L = params.l1 + params.l2
    # Straight arm (q2 = 0): height (l1 + l2) sin q1 crosses 0.9 L at q1 = asin(0.9).
    q1 = np.array([-1.0, 0.5, 1.3, 1.0, 1.2, 1.5])
    X = np.zeros((q1.size, 4))
    X[:, 0] = q1
    t_up, _ = to._up_time(X, 0.1, params)
    q_star = math.asin(0.9)
    assert (L * np.sin(q1) > 0.9 * L).tolist() == [False, False, True, False, True, True]
    assert t_up == pytest.approx(0.3 + 0.1 * (q_star - 1.0) / (1.2 - 1.0), rel=0.02)


def test_optimised_trajectory_satisfies_eq2_and_the_bounds(table1_traj):
    traj, plant = table1_traj, pb.Pendubot()
    h = traj.t[1] - traj.t[0]
    F = np.array([plant.dynamics(x, u) for x, u in zip(traj.X, traj.U)])
    defect = traj.X[1:] - traj.X[:-1] - 0.5 * h * (F[1:] + F[:-1])
    assert np.max(np.abs(defect)) < to.DEFECT_TOL
    assert np.allclose(traj.X[0], named_state("hanging"), atol=1e-8)
    assert np.allclose(traj.X[-1], [math.pi / 2, 0, 0, 0], atol=1e-8)
    assert np.max(np.abs(traj.U)) <= U_MAX + 1e-9


def test_tracker_ends_on_the_balancing_lqr(table1_traj):
    import control as ct

    plant = pb.Pendubot()
    A, B = plant.linearize((math.pi / 2, 0, 0, 0))
    K, P, _ = ct.lqr(A, B, np.diag([0.1, 0.1, 0.01, 0.01]), to.TRACKER_R)
    table = to.tvlqr_tables(plant, table1_traj, P)
    assert np.allclose(table[-1, 5:], np.asarray(K).ravel(), rtol=1e-6, atol=1e-8)
    assert np.allclose(table[0, :4], named_state("hanging"), atol=1e-8)


def test_compiled_tracker_command_interpolates_its_table():
    rng = np.random.default_rng(2)
    n, dt = 6, 0.01
    table = rng.normal(size=(n, 9))
    theta = np.concatenate([[7.0, 8.0], [n, dt], table.ravel()])  # at offset 2
    for t in rng.uniform(0, (n - 1) * dt, size=20):
        x = rng.normal(size=4)
        row = np.array([np.interp(t, np.arange(n) * dt, table[:, c]) for c in range(9)])
        e = x - row[:4]
        e[:2] = (e[:2] + math.pi) % (2 * math.pi) - math.pi
        want = row[4] - row[5:] @ e
        assert to.tvlqr_command(theta, 2, float(t), x) == pytest.approx(want, abs=1e-12)


def test_saved_trajectory_loads_and_refuses_another_plant_or_torque_limit(table1_traj, tmp_path):
    path = table1_traj.save(tmp_path / "up.npz")
    back = to.SwingUpTrajectory.load(path, params=pb.PendubotParams(), u_max=U_MAX)
    assert np.array_equal(back.X, table1_traj.X) and np.array_equal(back.U, table1_traj.U)
    with pytest.raises(pb.PendubotError, match=r"another plant \(m2 = 0.3402 there"):
        to.SwingUpTrajectory.load(path, params=pb.PendubotParams().replace(m2=0.4))
    with pytest.raises(pb.PendubotError, match="torque limit of 5 N m, not 6 N m"):
        to.SwingUpTrajectory.load(path, u_max=6.0)
    (tmp_path / "bad.npz").write_bytes(b"not a file of ours")
    with pytest.raises(pb.PendubotError, match="cannot read"):
        to.SwingUpTrajectory.load(tmp_path / "bad.npz")


def test_trajectory_supervisor_balances_table1_within_4_s(table1_traj):
    plant = pb.Pendubot()
    design = SwingUpSupervisor.design(plant, swingup="trajopt", trajectory=table1_traj)
    res = pb.simulate(plant, design, duration=5.0, dt=5e-5, x0=named_state("hanging"),
                      imperfections=pb.Imperfections(torque_limit=U_MAX))
    t_bal = balanced_at(res.t, res.x[:, 0], res.x[:, 1])
    assert res.status == "ok" and t_bal is not None and t_bal <= 4.0
    assert np.max(np.abs(res.tau)) <= U_MAX


@pytest.mark.parametrize("version, best_published", [("v1", 0.891), ("v2", 0.682)])
def test_shipped_leaderboard_designs_beat_the_best_published_entry(version, best_published):
    with lb.shipped_trajectory(version) as shipped:
        if shipped is None:
            pytest.skip(f"no shipped {version} design")
    _, run = lb.swingup_run(version, "swingup", "trajopt")
    # the best published scores: the shared README's "Published entries"
    assert run.score.success and run.score.score > best_published


def test_cli_refuses_a_trajectory_of_another_plant_in_one_line(table1_traj, tmp_path, capsys):
    from pendubot.cli.main import main

    path = table1_traj.save(tmp_path / "up.npz")
    (tmp_path / "p.toml").write_text("m2 = 0.4\n")
    code = main(["simulate", "--controller", "swingup", "--swingup", "trajopt",
                 "--trajectory", str(path), "--x0", "hanging",
                 "--params", str(tmp_path / "p.toml"),
                 "--duration", "0.01", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "another plant" in err[0]
    code = main(["simulate", "--controller", "swingup", "--trajectory", str(path),
                 "--duration", "0.01", "--out", str(tmp_path / "o2")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "--swingup trajopt" in err[-1]


def test_a_torque_limit_too_small_names_the_energy_the_swing_up_needs():
    plant = pb.Pendubot()
    need = plant.energy([math.pi / 2, 0, 0, 0]) - plant.energy(named_state("hanging"))
    with pytest.raises(pb.PendubotError, match=rf"must add {need:.3g} J.*at most pi u_max = "
                                               rf"0.942 J, so it needs 6 swing"):
        to.optimize_swingup(plant, 0.3, durations=(1.0,), knots=21, cache=False, max_iter=50)


@pytest.mark.parametrize("kind", to.GUESSES)
def test_first_guesses_run_from_the_start_to_the_upright_with_their_velocities(kind):
    X, U = to._guess(kind, 2.0, 401, to._HANGING)
    t = np.linspace(0.0, 2.0, 401)
    # the angles run from the start to the upright, where the guess is at rest (the start's
    # velocities are the constraint's to fix: the backswing guess sets q2 moving at once)
    assert np.allclose(X[0, :2], to._HANGING[:2]) and np.allclose(X[-1], [math.pi / 2, 0, 0, 0])
    for j in (0, 1):  # the velocity columns are the angles' derivatives
        assert np.allclose(X[1:-1, 2 + j], np.gradient(X[:, j], t)[1:-1], atol=2e-3)
    assert np.all(U == 0.0)


def test_unknown_guess_is_refused():
    with pytest.raises(pb.PendubotError, match="guesses must be some of direct, backswing"):
        to.optimize_swingup(pb.Pendubot(), 5.0, guesses=("spiral",), cache=False)
