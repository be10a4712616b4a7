"""The exosystem of section III-A with correction 1 (a sinusoid, not cosh/sinh)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb


def _rotation(a, t):
    """Closed form of expm(S t) for S = [[0,0,0],[0,0,a],[0,-a,0]] (hand computation)."""
    c, s = math.cos(a * t), math.sin(a * t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def test_sine_matrices_are_corrected_paper_ones():
    a, k = 2 * math.pi / 5, 1.0
    ex = pb.Exosystem.sine()
    np.testing.assert_array_equal(ex.S, [[0, 0, 0], [0, 0, a], [0, -a, 0]])
    np.testing.assert_array_equal(ex.Q, [0, k, 0])
    np.testing.assert_array_equal(ex.w0, [1, 0, 1])
    assert ex.nw == 3


@pytest.mark.parametrize("k,a", [(1.0, 2 * math.pi / 5), (math.radians(60), 2 * math.pi / 5),
                                 (0.3, 7.0)])
def test_sine_output_is_k_sin_at(k, a):
    ex = pb.Exosystem.sine(amplitude=k, omega=a)
    t = np.linspace(0.0, 12.0, 97)
    np.testing.assert_allclose(ex.y(t), k * np.sin(a * t), rtol=0, atol=1e-12)
    w = ex.w(t)
    assert w.shape == (97, 3)
    np.testing.assert_allclose(w[:, 0], 1.0, atol=1e-12)  # the constant mode
    np.testing.assert_allclose(w[:, 1], np.sin(a * t), atol=1e-12)
    np.testing.assert_allclose(w[:, 2], np.cos(a * t), atol=1e-12)
    assert float(ex.y(1.3)) == pytest.approx(k * math.sin(a * 1.3), abs=1e-12)
    assert ex.amplitude == pytest.approx(abs(k), rel=1e-4)


def test_w_satisfies_the_exosystem_ode():
    ex = pb.Exosystem.sine(0.7, 1.9)
    t, h = np.linspace(0, 4, 9), 1e-5
    dw = (ex.w(t + h) - ex.w(t - h)) / (2 * h)
    np.testing.assert_allclose(dw, ex.w(t) @ ex.S.T, atol=1e-8)


@pytest.mark.parametrize("dt", [5e-5, 1e-3, 0.1])
def test_transition_powers_equal_closed_form(dt):
    a = 2 * math.pi / 5
    ex = pb.Exosystem.sine(omega=a)
    Phi = ex.transition(dt)
    np.testing.assert_allclose(Phi, _rotation(a, dt), atol=1e-14)
    for n in (1, 7, 100, 1000):
        np.testing.assert_allclose(np.linalg.matrix_power(Phi, n), _rotation(a, n * dt),
                                   atol=1e-11)


def test_transition_recurrence_tracks_closed_form_over_a_paper_run():
    """The simulator's recurrence w_{k+1} = Phi w_k stays on the closed form for 20 s."""
    a, dt = 2 * math.pi / 5, 5e-3
    ex = pb.Exosystem.sine(omega=a)
    Phi = ex.transition(dt)
    w = ex.w0.copy()
    for _ in range(4000):
        w = Phi @ w
    np.testing.assert_allclose(w, _rotation(a, 20.0) @ ex.w0, atol=1e-11)


@pytest.mark.parametrize("kwargs,match", [
    ({"omega": 0.0}, "omega"), ({"omega": -1.0}, "omega"), ({"omega": float("nan")}, "omega"),
    ({"amplitude": float("inf")}, "amplitude"), ({"amplitude": "big"}, "amplitude"),
])
def test_sine_refuses_bad_arguments(kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.Exosystem.sine(**kwargs)


@pytest.mark.parametrize("S,Q,w0,match", [
    ([[0, 1, 2]], [1, 0, 0], [1, 0, 0], "square"),
    (np.eye(3), [1, 0], [1, 0, 0], "Q"),
    (np.eye(3), [1, 0, 0], [1, float("nan"), 0], "w0"),
    ([[0, "x"], [0, 0]], [1, 0], [1, 0], "S"),
])
def test_exosystem_refuses_bad_matrices(S, Q, w0, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.Exosystem(S=S, Q=Q, w0=w0)


def test_exosystem_arrays_are_read_only():
    ex = pb.Exosystem.sine()
    with pytest.raises(ValueError):
        ex.S[0, 0] = 1.0


def test_the_transitions_are_kept_for_the_steps_only():
    # transition(dt) is computed once per step; w(t) at arbitrary times keeps nothing
    ref = pb.Exosystem.sine(amplitude=1.0, omega=2.0)
    a = ref.transition(1e-3)
    a[0, 0] = 99.0  # a copy: the kept one is untouched
    assert ref.transition(1e-3)[0, 0] != 99.0
    ref.w(np.linspace(0.0, 5.0, 50))
    assert list(ref._transitions) == [1e-3]
