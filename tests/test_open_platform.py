"""Users' controllers (Python, numba), open loop, state feedback, the resumable Simulator."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import control
import numba
import numpy as np
import pytest

import pendubot as pb
from pendubot.control.ts_fuzzy import ts_law

DT = 1e-4
UP = (math.pi / 2, 0.0, 0.0, 0.0)
README = Path(__file__).resolve().parents[1] / "README.md"

EVERY = pb.Imperfections(torque_limit=5.0, controller_rate=1000.0, encoder_counts=4096,
                         velocity_cutoff=200.0, angle_noise=1e-3, velocity_noise=0.02,
                         torque_noise=0.05, viscous_friction=(0.01, 0.002),
                         coulomb_friction=(0.01, 0.0), input_delay=1e-3, actuator_lag=2e-3,
                         measurement_delay=2e-3, seed=7)


class TSInPython(pb.Controller):
    """Evaluates the built-in TS law from Python, as a user's controller would."""

    def __init__(self, ts, h):
        self.ts, self.h = ts, h
        self.reference = ts.reference
        self.calls = 0

    def control(self, t, x, ref):
        self.calls += 1
        return self.ts.control(t, x, w=ref.w, h=self.h)

    def reset(self):
        self.calls = 0


def arrays(res):
    return np.column_stack([res.t, res.x, res.u, res.tau, res.y_ref, res.x_meas])


def same_run(a, b, tol=0.0):
    assert a.status == b.status and a.diverged_at == b.diverged_at
    A, B = arrays(a), arrays(b)
    assert A.shape == B.shape
    assert np.max(np.abs(A - B), initial=0.0) <= tol
    for k, v in a.metrics().items():
        w = b.metrics()[k]
        if isinstance(v, float) and isinstance(w, float):
            assert abs(v - w) <= tol * max(1.0, abs(v)) or (math.isnan(v) and math.isnan(w)), k
        else:
            assert v == w, k


# -- Python controllers ---------------------------------------------------------------------

def test_python_controller_evaluating_ts_gives_the_compiled_ts_run(plant, ts):
    py = TSInPython(ts, DT)
    a = pb.simulate(plant, ts, duration=0.3, dt=DT, disturbance=pb.Disturbance.paper())
    b = pb.simulate(plant, py, duration=0.3, dt=DT, disturbance=pb.Disturbance.paper())
    same_run(a, b, tol=1e-12)
    assert py.calls == 3001  # every step and the final row


def test_python_controller_with_imperfections_and_a_1khz_rate(plant, ts):
    py = TSInPython(ts, 1e-3)
    real = pb.Pendubot(plant.params.scaled({"m2": 1.05}))
    a = pb.simulate(real, ts, duration=0.5, dt=DT, imperfections=EVERY)
    b = pb.simulate(real, py, duration=0.5, dt=DT, imperfections=EVERY)
    same_run(a, b, tol=1e-12)
    assert py.calls == 501  # at 1 kHz only


def test_a_plain_function_is_a_controller_and_sees_the_measured_state(plant):
    seen = []

    def damp(t, x):
        seen.append((t, x.copy()))
        return -0.1 * x[2]

    res = pb.simulate(plant, damp, duration=0.01, dt=1e-3, x0="hanging")
    assert len(seen) == 11 and seen[3][0] == pytest.approx(3e-3)
    np.testing.assert_array_equal(seen[3][1], res.x[3])
    np.testing.assert_array_equal(res.u, -0.1 * res.x[:, 2])


@pytest.mark.parametrize("bad, what", [
    (lambda t, x: float("nan"), "returned nan"),
    (lambda t, x: math.inf, "returned inf"),
    (lambda t, x: "1.0", "returned str"),
    (lambda t, x: np.zeros(2), "array of shape (2,)"),
    (lambda t, x: None, "returned NoneType"),
])
def test_bad_python_commands_are_one_error_naming_controller_and_time(plant, bad, what):
    with pytest.raises(pb.PendubotError, match=re.escape(what)) as info:
        pb.simulate(plant, bad, duration=0.01, dt=1e-3)
    assert "controller <lambda>" in str(info.value) and "t = 0 s" in str(info.value)


def test_a_controller_that_raises_names_itself_the_time_and_keeps_a_marked_partial_run(plant):
    class Boom(pb.Controller):
        def control(self, t, x, ref):
            if t >= 5e-3 - 1e-12:
                raise ZeroDivisionError("no gain")
            return 0.0

    with pytest.raises(pb.PendubotError, match=r"controller Boom raised ZeroDivisionError at "
                                               r"t = 0.005 s: no gain") as info:
        pb.simulate(plant, Boom(), duration=0.01, dt=1e-3)
    part = info.value.partial
    assert len(part.t) == 5 and part.t[-1] == pytest.approx(4e-3)


def test_reference_sample_has_y_and_its_derivatives(plant):
    got = []

    class Spy(pb.Controller):
        reference = pb.Exosystem.sine(amplitude=0.5, omega=2.0)

        def control(self, t, x, ref):
            got.append((t, ref))
            return 0.0

    pb.simulate(plant, Spy(), duration=0.01, dt=1e-3)
    t, ref = got[7]
    assert ref.y == pytest.approx(0.5 * math.sin(2 * t), abs=1e-12)
    assert ref.dy == pytest.approx(1.0 * math.cos(2 * t), abs=1e-12)
    assert ref.ddy == pytest.approx(-2.0 * math.sin(2 * t), abs=1e-12)


# -- numba laws -----------------------------------------------------------------------------

@numba.njit
def pd_law(t, x):
    return -20.0 * (x[0] - math.pi / 2) - 2.0 * x[2]


def pd_python(t, x):
    return -20.0 * (x[0] - math.pi / 2) - 2.0 * x[2]


def test_a_numba_law_with_the_full_protocol_equals_the_builtin_it_wraps(plant, ts):
    user = pb.NumbaLaw(ts_law, theta=ts.law_params(), reference=ts.reference)
    a = pb.simulate(plant, ts, duration=0.2, dt=DT, imperfections=EVERY)
    b = pb.simulate(plant, user, duration=0.2, dt=DT, imperfections=EVERY)
    same_run(a, b)


def test_a_numba_law_of_t_and_x_equals_the_same_arithmetic_in_python(plant):
    x0 = (math.pi / 2 + 0.05, 0.0, 0.0, 0.0)
    a = pb.simulate(plant, pd_law, duration=0.2, dt=DT, x0=x0)
    b = pb.simulate(plant, pd_python, duration=0.2, dt=DT, x0=x0)
    same_run(a, b, tol=1e-12)


def test_numba_laws_in_batches_equal_single_runs(plant):
    x0s = [(math.pi / 2 + 0.01 * i, 0.0, 0.0, 0.0) for i in range(40)]
    batch = pb.simulate_batch(plant, pd_law, duration=0.1, dt=DT, x0=x0s)
    assert batch.lockstep
    for i in (0, 17, 39):
        single = pb.simulate(plant, pd_law, duration=0.1, dt=DT, x0=x0s[i])
        assert batch.run_metrics(i) == single.metrics()


def test_python_controllers_in_a_batch_equal_single_runs(plant):
    x0s = [(math.pi / 2 + 0.01 * i, 0.0, 0.0, 0.0) for i in range(3)]
    batch = pb.simulate_batch(plant, pd_python, duration=0.05, dt=DT, x0=x0s, record_every=10)
    for i in range(3):
        single = pb.simulate(plant, pd_python, duration=0.05, dt=DT, x0=x0s[i], record_every=10)
        assert batch.run_metrics(i) == single.metrics()
        np.testing.assert_array_equal(batch.result(i).x, single.x)


def test_numba_law_of_the_wrong_signature_is_refused(plant):
    @numba.njit
    def three(t, x, y):
        return 0.0

    with pytest.raises(pb.PendubotError, match="must take"):
        pb.simulate(plant, three, duration=0.01, dt=1e-3)

    @numba.njit
    def tuple_out(t, x):
        return (1.0, 2.0)

    with pytest.raises(pb.PendubotError, match="numba law cannot run"):
        pb.simulate(plant, tuple_out, duration=0.01, dt=1e-3)


def test_numba_law_returning_nan_is_an_error_of_that_controller(plant):
    @numba.njit
    def nan_later(t, x):
        return 0.0 if t < 0.004 else math.nan

    with pytest.raises(pb.PendubotError, match=r"controller nan_later returned nan at "
                                               r"t = 0.004 s"):
        pb.simulate(plant, nan_later, duration=0.01, dt=1e-3)


# -- open loop and state feedback ------------------------------------------------------------

def test_zero_torque_from_hanging_stays_at_the_equilibrium(plant):
    res = pb.simulate(plant, pb.OpenLoop(0.0), duration=1.0, dt=1e-3, x0="hanging")
    assert res.status == "ok"
    np.testing.assert_allclose(res.x[-1], [-math.pi / 2, 0, 0, 0], atol=1e-12)
    assert np.all(res.tau == 0.0)


def test_open_loop_array_and_function_of_t_give_the_same_torques(plant):
    dt = 1e-3
    f = lambda t: 0.3 * math.sin(5 * t)  # noqa: E731
    samples = np.array([f(k * dt) for k in range(501)])
    a = pb.simulate(plant, pb.OpenLoop(samples, dt=dt), duration=0.5, dt=dt, x0="hanging")
    b = pb.simulate(plant, pb.OpenLoop(f), duration=0.5, dt=dt, x0="hanging")
    np.testing.assert_array_equal(a.tau, samples)
    same_run(a, b)


def test_open_loop_array_holds_its_last_sample(plant):
    res = pb.simulate(plant, pb.OpenLoop([0.1, 0.2], dt=1e-3), duration=0.005, dt=1e-3)
    np.testing.assert_array_equal(res.u, [0.1, 0.2, 0.2, 0.2, 0.2, 0.2])


@pytest.mark.parametrize("u", ["1", [[1.0]], [], float("nan"), 1j])
def test_open_loop_refuses_bad_torques(u):
    with pytest.raises(pb.PendubotError):
        pb.OpenLoop(u, dt=1e-3)


def test_state_feedback_takes_lqr_results_and_balances(plant):
    A, B = plant.linearize(UP)
    K, S, E = control.lqr(A, B, np.diag([10.0, 10.0, 1.0, 1.0]), 1.0)
    fb = pb.StateFeedback(K, UP)
    x = np.array([math.pi / 2 + 0.1, -0.05, 0.2, 0.0])
    assert fb.control(0.0, x) == pytest.approx(float(-(K @ (x - np.array(UP)))[0]), rel=1e-14)
    # angles are wrapped: one turn more is the same error
    x_turn = x + np.array([2 * math.pi, -2 * math.pi, 0, 0])
    assert fb.control(0.0, x_turn) == pytest.approx(fb.control(0.0, x), abs=1e-12)
    res = pb.simulate(plant, pb.StateFeedback((K, S, E), UP), duration=3.0, dt=1e-3,
                      x0=x, method="rk4")
    assert res.status == "ok" and np.max(np.abs(res.x[-1] - UP)) < 1e-3  # from 0.2


def test_state_feedback_refuses_a_gain_of_the_wrong_shape():
    with pytest.raises(pb.PendubotError, match="shape"):
        pb.StateFeedback(np.ones(3), UP)


def test_linearize_as_statespace(plant):
    A, B = plant.linearize(UP)
    sys_ = plant.linearize(UP, as_statespace=True)
    assert isinstance(sys_, control.StateSpace)
    np.testing.assert_array_equal(sys_.A, A)
    np.testing.assert_array_equal(sys_.B, B)


# -- the resumable simulator -----------------------------------------------------------------

@pytest.mark.parametrize("pieces", [[1, 2, 997, 1000, 6000], [4500, 500, 1, 1, 2998]])
def test_pieces_give_the_bits_of_one_run_with_every_imperfection(plant, ts, pieces):
    real = pb.Pendubot(plant.params.scaled({"m2": 1.05}))
    whole = pb.simulate(real, ts, duration=0.8, dt=DT, imperfections=EVERY,
                        disturbance=pb.Disturbance.paper())
    sim = pb.Simulator(real, ts, dt=DT, imperfections=EVERY, disturbance=pb.Disturbance.paper(),
                       horizon=0.8)
    mid = None
    for n in pieces:
        sim.step(n)
        if mid is None:
            mid = sim.result()  # a look in between changes nothing
    assert sim.steps == 8000 and sim.t == pytest.approx(0.8)
    same_run(whole, sim.result())
    np.testing.assert_array_equal(mid.x, whole.x[: len(mid.x)])


def test_run_and_step_agree_and_reset_starts_again(plant, ts):
    sim = pb.Simulator(plant, ts, dt=DT, horizon=0.2)
    sim.run(0.1).run(0.1)
    first = sim.result()
    sim.reset()
    assert sim.t == 0.0
    sim.step(2000)
    same_run(first, sim.result())
    np.testing.assert_array_equal(sim.x, first.x[-1])


def test_apply_holds_a_torque_and_push_adds_a_pulse(plant):
    sim = pb.Simulator(plant, pb.OpenLoop(0.0), dt=1e-3, x0="hanging")
    sim.apply(0.5, 10)
    sim.step(5)
    sim.push(1.0, 0.003)
    sim.step(5)
    res = sim.result()
    np.testing.assert_array_equal(res.u[:10], 0.5)
    np.testing.assert_array_equal(res.u[10:20], 0.0)
    np.testing.assert_array_equal(res.tau[15:18], 1.0)
    np.testing.assert_array_equal(res.tau[19:21], 0.0)


def test_a_diverged_simulator_takes_no_more_steps(plant):
    sim = pb.Simulator(plant, pb.OpenLoop(100.0), dt=1e-3, max_speed=5.0)
    sim.run(10.0)
    assert sim.status == "diverged"
    t = sim.t
    sim.step(100)
    assert sim.t == t and sim.result().status == "diverged"


@pytest.mark.parametrize("call", [lambda s: s.step(-1), lambda s: s.step(1.5),
                                  lambda s: s.apply(float("nan")), lambda s: s.push(1.0, 0.0),
                                  lambda s: s.reset(x0="sideways"), lambda s: s.run(-1.0)])
def test_simulator_bad_input_is_one_error(plant, call):
    sim = pb.Simulator(plant, pb.OpenLoop(0.0), dt=1e-3)
    with pytest.raises(pb.PendubotError):
        call(sim)


# -- registry and the CLI --------------------------------------------------------------------

def test_register_controller_names_a_factory_for_the_tools(plant):
    from pendubot.control.registry import CONTROLLERS, make_controller

    def factory(plant, reference, gain=2.0):
        return pb.StateFeedback([gain, 0, 0, 0], UP, reference=reference)

    pb.register_controller("test-fb", factory, "a test")
    try:
        c = make_controller("test-fb", plant, pb.Exosystem.sine(), gain=3.0)
        assert isinstance(c, pb.StateFeedback) and c.K[0, 0] == 3.0
        with pytest.raises(pb.PendubotError, match="already registered"):
            pb.register_controller("test-fb", factory)
    finally:
        CONTROLLERS._specs.pop("test-fb")


USER_FILE = '''
import math
import numba
import pendubot as pb


@numba.njit
def damped(t, x):
    return -0.5 * x[2]


def tuned(plant, reference):
    return pb.TSFuzzyRegulator.paper(plant, reference)


def broken(plant, reference):
    raise RuntimeError("no design")
'''


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pendubot", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_cli_runs_a_controller_from_a_file(tmp_path):
    f = tmp_path / "mine.py"
    f.write_text(USER_FILE)
    out = tmp_path / "run"
    p = _cli("simulate", "--controller", f"{f}:damped", "--duration", "0.01", "--dt", "1e-3",
             "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert (out / "trajectory.csv").exists()
    p = _cli("simulate", "--controller", f"{f}:tuned", "--duration", "0.01", "--dt", "1e-3",
             "--out", str(tmp_path / "run2"))
    assert p.returncode == 0, p.stderr


@pytest.mark.parametrize("spec, msg", [
    ("nofile.py:x", "not found"),
    ("{f}:missing", "has no 'missing'"),
    ("{f}:broken", "factory raised RuntimeError: no design"),
    ("no_such_module_xyz:NAME", "cannot import module"),
])
def test_cli_bad_user_controllers_are_one_line_exit_2(tmp_path, spec, msg):
    f = tmp_path / "mine.py"
    f.write_text(USER_FILE)
    p = _cli("simulate", "--controller", spec.format(f=f), "--duration", "0.01", "--dt", "1e-3",
             "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert p.returncode == 2
    assert msg in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


# -- the README's examples --------------------------------------------------------------------

def _section_code(title: str) -> str:
    text = README.read_text()
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, f"README has no section {title!r}"
    blocks = re.findall(r"```python\n(.*?)```", m.group(1), re.S)
    assert blocks, f"README section {title!r} has no python example"
    return "\n".join(blocks)


@pytest.mark.parametrize("title", ["Your own controller", "Open loop and stepping"])
def test_readme_examples_run_as_written(title, tmp_path):
    code = _section_code(title)
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                       text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
