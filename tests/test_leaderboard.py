"""The double_pendulum leaderboard scorer, their plant and task, and ``PendubotParams.l2``.

The published values of ``shared/benchmarks/double-pendulum-leaderboard/README.md`` are the
independent reference for the scorer; the metric functions are also checked on small
trajectories worked out by hand, and the plant and the row layout against the from-first-
principles model of ``reference_impl`` (one RK4 step per row).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis import leaderboard as lb
from reference_impl import rk4_step

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks" / \
    "double-pendulum-leaderboard"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"the shared benchmark folder {SHARED} is absent (it sits beside "
                                "the repository clone in CI and on the project machine)")

#: README, "Published entries" (the iLQR + Riccati-gain tracker rows).
PUBLISHED = {
    "v1": dict(success=True, swingup_time=4.2, energy=9.061144696, max_tau=1.657522246,
               integ_tau=2.644511164, tau_cost=1.971605490, tau_smoothness=0.008424728554,
               velocity_cost=137.2009493, score=0.8467776957),
    "v2": dict(success=True, swingup_time=4.13, energy=9.529696855, tau_cost=1.254578951,
               tau_smoothness=0.005226075500, velocity_cost=211.3409450, score=0.5360782662),
}


def shared_file(version: str) -> Path:
    return SHARED / f"{version}_ilqr_riccati_lqr.csv"


# -- PendubotParams.l2 ----------------------------------------------------------------------------

def test_l2_is_optional_and_not_part_of_the_dynamics_array():
    p = pb.PendubotParams()
    assert p.l2 is None
    assert "l2" not in p.to_dict()
    q = p.replace(l2=0.25)
    assert q.l2 == 0.25 and q.to_dict()["l2"] == 0.25
    assert np.array_equal(q.as_array(), p.as_array())  # the dynamics do not change
    assert pb.PendubotParams.from_mapping(q.to_dict()) == q


@pytest.mark.parametrize("bad", [0, -0.2, float("nan"), float("inf"), "abc", True, [0.2]])
def test_l2_refuses_bad_values_naming_it(bad):
    with pytest.raises(pb.PendubotError, match=r"\bl2\b"):
        pb.PendubotParams(l2=bad)


def test_scaling_an_unset_l2_is_refused():
    with pytest.raises(pb.PendubotError, match="l2"):
        pb.PendubotParams().scaled({"l2": 2.0})
    assert pb.PendubotParams(l2=0.1).scaled({"l2": 2.0}).l2 == pytest.approx(0.2)


@needs_shared
@pytest.mark.parametrize("version,l1,l2", [("v1", 0.3, 0.2), ("v2", 0.2, 0.3)])
def test_the_shared_params_files_load_with_the_params_reader(version, l1, l2):
    p = pb.PendubotParams.from_toml(SHARED / f"params_{version}.toml")
    assert (p.l1, p.l2) == (l1, l2)
    assert lb.leaderboard_params(version) == p  # the copy shipped in the package is the same


def test_the_shipped_plants_are_their_robots_with_inertias_about_the_centres_of_mass():
    # Their leaderboard pages give the inertias about the joints (I_joint = I_cm + m r^2).
    about_joint = {"v1": (0.053470810264216295, 0.02392374528789766),
                   "v2": (0.031887199591513114, 0.05086984812807257)}
    for version, (j1, j2) in about_joint.items():
        p = lb.leaderboard_params(version)
        assert p.I1 + p.m1 * p.lc1 ** 2 == pytest.approx(j1, rel=1e-12)
        assert p.I2 + p.m2 * p.lc2 ** 2 == pytest.approx(j2, rel=1e-12)


# -- the published numbers --------------------------------------------------------------------------

@needs_shared
@pytest.mark.parametrize("version", ["v1", "v2"])
def test_scoring_the_shared_trajectories_reproduces_the_published_table(version):
    s = lb.score_file(shared_file(version), version)
    pub = PUBLISHED[version]
    assert s.success is pub["success"]
    assert s.swingup_time == pytest.approx(pub["swingup_time"], rel=0, abs=1e-6)
    for name in ("energy", "max_tau", "integ_tau", "tau_cost", "tau_smoothness",
                 "velocity_cost", "score"):
        if name in pub:
            assert getattr(s, name) == pytest.approx(pub[name], rel=1e-6, abs=0), name


@needs_shared
def test_the_plant_and_their_rows_obey_one_rk4_step_of_the_reference_model(sym):
    """v2 rows are (t_k, x_k, u_k); the archived v1 rows are shifted, (t_k+1, x_k+1, u_k)."""
    for version, shift in (("v2", 0), ("v1", 1)):
        T, X, U = lb.read_trajectory(shared_file(version))
        p = lb.leaderboard_params(version).as_array()
        x = lb.from_their_state(X)

        def f(state, tau):
            return np.asarray(sym.f(p, state, tau), dtype=float).ravel()

        rows = range(0, T.size - 2, 25)
        err = max(np.abs(rk4_step(f, x[k], U[k + shift, 0], lb.TASK_DT) - x[k + 1]).max()
                  for k in rows)
        assert err < 1e-12, version
        other = max(np.abs(rk4_step(f, x[k], U[k + 1 - shift, 0], lb.TASK_DT) - x[k + 1]).max()
                    for k in rows)
        assert other > 1e-4, version  # the other alignment is clearly wrong
    # the first v1 row is one step from rest hanging down with its own torque u_0
    T, X, U = lb.read_trajectory(shared_file("v1"))
    p = lb.leaderboard_params("v1").as_array()
    x1 = rk4_step(lambda s, t: np.asarray(sym.f(p, s, t), dtype=float).ravel(),
                  np.array(lb.HANGING), U[0, 0], lb.TASK_DT)
    np.testing.assert_allclose(x1, lb.from_their_state(X[0]), rtol=0, atol=1e-15)
    assert T[0] == pytest.approx(lb.TASK_DT)


# -- the metrics on trajectories worked out by hand --------------------------------------------------

def test_angles_and_end_effector_height():
    np.testing.assert_array_equal(lb.to_their_state(lb.HANGING), [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(lb.from_their_state([math.pi, 0, 1, 2]),
                               [math.pi / 2, 0, 1, 2])
    X = np.array([[0, 0, 0, 0], [math.pi, 0, 0, 0], [math.pi / 2, 0, 0, 0],
                  [math.pi, math.pi, 0, 0]], dtype=float)
    np.testing.assert_allclose(lb.end_effector_height(X, 0.3, 0.2), [-0.5, 0.5, 0.0, 0.1],
                               atol=1e-15)
    # 0.9 (l1 + l2) = 0.45 m against 0.3 + 0.2 cos q2 at q1 = pi: 0.372 (q2 = 1.2), 0.476 (-0.5)
    np.testing.assert_array_equal(lb.is_up([[math.pi, 0, 0, 0], [math.pi, 1.2, 0, 0],
                                            [math.pi, -0.5, 0, 0]], 0.3, 0.2),
                                  [True, False, True])


def _updown(pattern: str) -> np.ndarray:
    """States with the end effector up ('U', q1 = pi) or hanging ('d', q1 = 0)."""
    return np.array([[math.pi if c == "U" else 0.0, 0, 0, 0] for c in pattern])


@pytest.mark.parametrize("pattern,expected", [
    ("dUdUUd", 3.0),   # final run of up rows before the last row starts at row 3
    ("dUdUUU", 3.0),   # the last row does not matter
    ("dUUUUd", 1.0),
    ("UUUUUd", 0.0),
    ("ddddUU", 4.0),
    ("dddddU", 5.0),   # second-to-last row not up: T[-1]
    ("ddddUd", 4.0),
])
def test_swingup_time_walks_back_from_the_second_to_last_row(pattern, expected):
    T = np.arange(6.0)
    assert lb.swingup_time(T, _updown(pattern), 0.3, 0.2, t_final=5.0) == expected


def test_swingup_time_is_infinite_for_a_trajectory_that_stopped_early():
    T = np.arange(6.0)
    assert lb.swingup_time(T, _updown("dUUUUU"), 0.3, 0.2, t_final=10.0) == math.inf
    # 0.99 t_final is enough
    assert lb.swingup_time(T, _updown("dUUUUU"), 0.3, 0.2, t_final=5.0 / 0.99) == 1.0


def test_energy_is_the_work_of_each_row_over_the_next_angle_step():
    X = np.array([[0, 0, 0, 0], [1, -1, 0, 0], [3, -1, 0, 0]], dtype=float)
    U = np.array([[2, 1], [-1, 3], [5, 7]], dtype=float)
    assert lb.energy(X, U[:, 0]) == pytest.approx(1 * 2 + 2 * 1)  # the last torque not used
    assert lb.energy(X, U) == pytest.approx(1 * 2 + 2 * 1 + 1 * 1 + 0 * 3)


def test_torque_and_velocity_sums_use_the_time_steps_of_rows_0_to_n_minus_2():
    T = np.array([0.0, 0.5, 1.5])
    U = np.array([2.0, -4.0, 100.0])
    assert lb.max_tau(U) == 100.0
    assert lb.max_tau(np.array([[1.0, 0.0], [-3.0, 0.0]])) == 3.0
    assert lb.integrated_torque(T, U) == pytest.approx(2 * 0.5 + 4 * 1.0)
    assert lb.torque_cost(T, U) == pytest.approx(4 * 0.5 + 16 * 1.0)
    X = np.array([[0, 0, 1, 1], [0, 0, 2, 0], [0, 0, 9, 9]], dtype=float)
    assert lb.velocity_cost(T, X) == pytest.approx((1 + 1) * 0.5 + (4 + 0) * 1.0)


def test_torque_smoothness_is_the_population_std_of_the_differences():
    assert lb.torque_smoothness([0.0, 1.0, 3.0, 6.0]) == pytest.approx(math.sqrt(2.0 / 3.0))
    U = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.0]])  # joint 2: diffs 2, 0 -> std 1
    assert lb.torque_smoothness(U) == pytest.approx(0.5 + 1.0)


ZERO = dict(swingup_time=0.0, max_tau=0.0, energy=0.0, integ_tau=0.0, tau_cost=0.0,
            tau_smoothness=0.0, velocity_cost=0.0)


def test_score_v1_is_one_minus_the_weighted_normalised_criteria():
    assert lb.score_v1(success=True, **ZERO) == 1.0
    assert lb.score_v1(success=True, **{**ZERO, "swingup_time": 5.0}) == pytest.approx(0.9)
    assert lb.score_v1(success=True, **{**ZERO, "tau_smoothness": 6.0}) == pytest.approx(0.9)
    at_norm = dict(swingup_time=10, max_tau=6, energy=100, integ_tau=60, tau_cost=360,
                   tau_smoothness=12, velocity_cost=1000)
    assert lb.score_v1(success=True, **at_norm) == pytest.approx(0.0, abs=1e-15)
    assert lb.score_v1(success=False, **ZERO) == 0.0


def test_score_v2_is_one_minus_the_mean_tanh_of_five_criteria():
    assert lb.score_v2(success=True, **ZERO) == 1.0
    half = 0.1 * math.atanh(0.5) / math.pi  # tanh(pi c / 0.1) = 1/2
    assert lb.score_v2(success=True, **{**ZERO, "tau_smoothness": half}) == pytest.approx(0.9)
    assert lb.score_v2(success=True, **{**ZERO, "velocity_cost": 400 * math.atanh(0.5) / math.pi,
                                        "max_tau": 1e9, "integ_tau": 1e9}) == pytest.approx(0.9)
    assert lb.score_v2(success=False, **ZERO) == 0.0


def test_a_trajectory_that_never_swings_up_scores_zero():
    T = np.arange(5000) * lb.TASK_DT
    X = np.zeros((5000, 4))
    s = lb.score_trajectory(T, X, np.zeros(5000), "v1")
    assert s.success is False and s.swingup_time == T[-1] and s.score == 0.0
    assert s.to_dict()["success"] is False
    early = lb.score_trajectory(T[:100], X[:100], np.zeros(100), "v2")
    assert early.swingup_time == math.inf and early.to_dict()["swingup_time"] is None


def test_score_record_is_frozen_with_the_fields_in_order():
    s = lb.score_trajectory(np.arange(3.0), np.zeros((3, 4)), np.zeros(3), "v1")
    assert tuple(s.to_dict()) == lb.SCORE_FIELDS
    with pytest.raises(AttributeError):
        s.score = 1.0  # type: ignore[misc]


# -- their files -------------------------------------------------------------------------------------

def test_write_then_read_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(3)
    T = np.arange(7) * 0.002
    X = rng.standard_normal((7, 4))
    U = rng.standard_normal(7)
    path = lb.write_trajectory(tmp_path / "t.csv", T, X, U)
    assert path.read_text().splitlines()[0] == ",".join(lb.CSV_COLUMNS)
    T2, X2, U2 = lb.read_trajectory(path)
    assert np.array_equal(T2, T) and np.array_equal(X2, X)
    assert np.array_equal(U2, np.column_stack([U, np.zeros(7)]))


@needs_shared
def test_a_shared_file_written_again_scores_the_same(tmp_path):
    T, X, U = lb.read_trajectory(shared_file("v2"))
    lb.write_trajectory(tmp_path / "again.csv", T, X, U)
    assert lb.score_file(tmp_path / "again.csv", "v2") == lb.score_file(shared_file("v2"), "v2")


HEADER = ",".join(lb.CSV_COLUMNS)
GOOD_ROWS = "0,0,0,0,0,0.1,0\n0.002,0,0,0,0,0.2,0\n0.004,0,0,0,0,0.3,0\n"


@pytest.mark.parametrize("text,match", [
    ("t,q1,q2,dq1,dq2,u,tau\n" + GOOD_ROWS, "header"),
    ("time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1\n" + GOOD_ROWS, "header"),
    ("", "header"),
    (HEADER + "\n0,0,0,0,0,0.1,0\n0.002,0,nan,0,0,0.2,0\n", "pos_meas2 of data row 1"),
    (HEADER + "\n0,0,0,0,0,0.1,0\n0.002,0,0,0,0,inf,0\n", "tau_con1"),
    (HEADER + "\n0,0,0,0,0,0.1\n0.002,0,0,0,0,0.2\n", "7 numbers"),
    (HEADER + "\n0,0,0,0,0,0.1,0\n0.002,0,0,0,0\n", "7 numbers"),
    (HEADER + "\n0,0,0,0,0,x,0\n0.002,0,0,0,0,0.2,0\n", "7 numbers"),
    (HEADER + "\n0,0,0,0,0,0.1,0\n", "2 rows"),
    (HEADER + "\n", "2 rows"),
    (HEADER + "\n0.002,0,0,0,0,0.1,0\n0.002,0,0,0,0,0.2,0\n", "increase"),
    # an acrobot file: the shoulder passive, the elbow driven
    (HEADER + "\n0,0,0,0,0,0,0.5\n0.002,0,0,0,0,0,0.4\n", "another plant"),
])
def test_bad_trajectory_files_give_one_pendubot_error(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(pb.PendubotError, match=match):
        lb.score_file(path, "v1")


def test_missing_directory_and_binary_files_give_one_pendubot_error(tmp_path):
    with pytest.raises(pb.PendubotError, match="not found"):
        lb.score_file(tmp_path / "nope.csv", "v1")
    with pytest.raises(pb.PendubotError, match="directory"):
        lb.score_file(tmp_path, "v1")
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(pb.PendubotError, match="UTF-8"):
        lb.score_file(tmp_path / "bin.csv", "v1")


@pytest.mark.parametrize("T,X,U,match", [
    (np.arange(3.0), np.zeros((3, 3)), np.zeros(3), r"X must have shape \(3, 4\)"),
    (np.arange(3.0), np.zeros((2, 4)), np.zeros(3), r"X must have shape \(3, 4\)"),
    (np.arange(3.0), np.zeros((3, 4)), np.zeros((3, 3)), "U must have shape"),
    (np.arange(3.0), np.zeros((3, 4)), np.zeros(4), "U must have shape"),
    (np.zeros((3, 1)), np.zeros((3, 4)), np.zeros(3), "T must have shape"),
    (np.arange(1.0), np.zeros((1, 4)), np.zeros(1), "N >= 2"),
    (np.array([0.0, 2.0, 1.0]), np.zeros((3, 4)), np.zeros(3), "T must increase"),
    (np.arange(3.0), np.full((3, 4), np.nan), np.zeros(3), "X must be finite"),
    (np.arange(3.0), np.zeros((3, 4)), ["a", "b", "c"], "U must be an array of numbers"),
    (np.arange(3.0), np.zeros((3, 4)), np.column_stack([np.zeros(3), np.ones(3)]),
     "another plant"),
])
def test_bad_arrays_give_one_pendubot_error(T, X, U, match):
    with pytest.raises(pb.PendubotError, match=match):
        lb.score_trajectory(T, X, U, "v1")


def test_unknown_version_is_refused():
    with pytest.raises(pb.PendubotError, match="v3"):
        lb.score_trajectory(np.arange(3.0), np.zeros((3, 4)), np.zeros(3), "v3")
    with pytest.raises(pb.PendubotError, match="v3"):
        lb.leaderboard_plant("v3")


# -- their task, through pendubot.simulate ------------------------------------------------------------

@pytest.fixture(scope="module")
def ts_task_run():
    """The TS regulator (y_ref = 0) on the v2 task: from hanging it saturates at 6 N m."""
    plant = lb.leaderboard_plant("v2")
    design = pb.TSFuzzyRegulator.paper(plant, pb.Exosystem.sine(amplitude=0.0))
    return lb.run_task(design, "v2")


def test_task_rows_are_their_layout_steps_0_to_4999(ts_task_run):
    run = ts_task_run
    assert run.result.config["method"] == "rk4" and run.result.config["dt"] == lb.TASK_DT
    assert run.result.t.size == 5001  # the final state at 10 s is not a step
    assert run.T.shape == (5000,) and run.X.shape == (5000, 4) and run.U.shape == (5000, 2)
    np.testing.assert_array_equal(run.T, np.arange(5000) * lb.TASK_DT)
    np.testing.assert_array_equal(run.X[0], [0.0, 0.0, 0.0, 0.0])  # at rest, hanging (theirs)
    np.testing.assert_array_equal(run.X[:, 0], run.result.x[:5000, 0] + math.pi / 2)


def test_task_scores_the_applied_clipped_torque(ts_task_run):
    run = ts_task_run
    u = run.result.u[:5000]
    assert np.abs(u).max() > lb.TASK_TORQUE_LIMIT  # the controller asks for more ...
    np.testing.assert_array_equal(run.U[:, 0], np.clip(u, -6.0, 6.0))  # ... the plant gets 6
    assert np.all(run.U[:, 1] == 0.0)
    assert run.score.max_tau == 6.0


def test_task_rows_obey_one_rk4_step_of_the_reference_model_with_the_row_torque(ts_task_run, sym):
    run = ts_task_run
    p = lb.leaderboard_params("v2").as_array()
    x = lb.from_their_state(run.X)

    def f(state, tau):
        return np.asarray(sym.f(p, state, tau), dtype=float).ravel()

    for k in range(0, 4999, 97):
        np.testing.assert_allclose(rk4_step(f, x[k], run.U[k, 0], lb.TASK_DT), x[k + 1],
                                   rtol=1e-11, atol=1e-11)


def test_task_written_in_their_layout_scores_the_same(ts_task_run, tmp_path):
    run = ts_task_run
    path = lb.write_trajectory(tmp_path / "trajectory.csv", run.T, run.X, run.U)
    assert lb.score_file(path, "v2") == run.score
    # this controller only tracks near the top: from hanging it spins the arm, no swing-up
    assert run.score.success is False and run.score.score == 0.0


def test_a_result_with_thinned_rows_is_refused():
    plant = lb.leaderboard_plant("v1")
    design = pb.TSFuzzyRegulator.paper(plant, pb.Exosystem.sine(amplitude=0.0))
    res = pb.simulate(plant, design, duration=0.02, dt=0.002, method="rk4", record_every=2)
    with pytest.raises(pb.PendubotError, match="record_every"):
        lb.trajectory_from_result(res)
