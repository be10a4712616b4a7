"""The energy-based swing-up law (Fantoni, Lozano and Spong 2000): its defining property
``dV/dt = -kV dq1^2`` along the from-first-principles model, and the gain condition."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis.leaderboard import leaderboard_plant
from pendubot.control.energy_swingup import EnergySwingUp, energy_swingup_law
from pendubot.model.kernels import angle_trig
from reference_impl import random_params

PLANTS = {"table1": pb.Pendubot(), "v1": leaderboard_plant("v1"), "v2": leaderboard_plant("v2")}


def _states(rng, n):
    """States over the whole circle, hanging to upright, slow to fast."""
    return np.column_stack([rng.uniform(-math.pi, math.pi, n), rng.uniform(-math.pi, math.pi, n),
                            rng.uniform(-6, 6, n), rng.uniform(-10, 10, n)])


@pytest.mark.parametrize("name", list(PLANTS))
def test_dv_dt_is_minus_kv_dq1_squared_along_the_reference_dynamics(name, sym):
    plant = PLANTS[name]
    design = EnergySwingUp.design(plant)
    p = plant.p
    e_top = float(sym.energy(p, math.pi / 2, 0.0, 0.0, 0.0))

    def V(x):  # the Lyapunov function from the reference model's energy
        e = float(sym.energy(p, *x))
        return 0.5 * (design.kE * (e - e_top) ** 2 + design.kD * x[2] ** 2
                      + design.kP * (x[0] - math.pi / 2) ** 2)

    rng = np.random.default_rng(7)
    eps = 1e-6
    for x in _states(rng, 40):
        tau = design.torque(x)
        f = np.asarray(sym.f(p, x, tau), dtype=float).ravel()
        dv = (V(x + eps * f) - V(x - eps * f)) / (2 * eps)  # along the flow, tau held
        assert dv == pytest.approx(-design.kV * x[2] ** 2, rel=1e-6, abs=1e-6 * (1 + V(x)))
        assert design.lyapunov(x) == pytest.approx(V(x), rel=1e-12, abs=1e-12)


def test_the_law_kernel_and_the_numpy_method_agree_and_take_their_theta():
    design = EnergySwingUp.design(PLANTS["v1"])
    theta = design.law_params()
    assert theta.shape == (12,)
    np.testing.assert_array_equal(theta[:8], PLANTS["v1"].p)
    np.testing.assert_array_equal(theta[8:], [design.kE, design.kD, design.kP, design.kV])
    xs = _states(np.random.default_rng(1), 5)
    batch = design.torque(xs)
    assert batch.shape == (5,)
    for x, u in zip(xs, batch):
        assert energy_swingup_law(theta, 0.3, x, angle_trig(x[0], x[1]), np.zeros(3),
                                  np.zeros(4), 1e-3) == u


def test_from_hanging_at_rest_it_pushes_towards_the_top():
    # V = kE/2 (2 E_top)^2 + kP/2 pi^2 at rest hanging; dq1 = 0 so dV/dt = 0 there, and the
    # law's torque at rest is kP pi Delta / den > 0 (q1 below pi/2 is pulled up)
    for plant in PLANTS.values():
        design = EnergySwingUp.design(plant)
        assert design.torque([-math.pi / 2, 0, 0, 0]) > 0
        assert abs(design.torque([math.pi / 2, 0, 0, 0])) < 1e-12  # the top at rest is kept


@pytest.mark.parametrize("name", list(PLANTS))
def test_the_gain_condition_bounds_the_denominator_away_from_zero(name):
    plant = PLANTS[name]
    d = EnergySwingUp.design(plant)
    # kD_min from its definition, the largest Delta found on a grid of q2
    q2 = np.linspace(-math.pi, math.pi, 3601)
    delta_max = max(np.linalg.det(plant.mass_matrix([0.0, a])) for a in q2)
    d22 = plant.mass_matrix([0.0, 0.0])[1, 1]
    assert d.kD_min == pytest.approx(2 * d.kE * d.E_top * delta_max / d22, rel=1e-9)
    assert d.E_top == pytest.approx(plant.energy([math.pi / 2, 0, 0, 0]), rel=1e-15)
    assert d.kD == pytest.approx(1.5 * d.kD_min)
    # the denominator stays above kD D22 - 2 kE E_top max Delta at every state
    floor = d.kD * d22 - 2 * d.kE * d.E_top * delta_max
    assert floor > 0
    for x in _states(np.random.default_rng(3), 200):
        assert d.denominator(x) >= floor * (1 - 1e-12)
    # just above the bound the design is accepted, at or below it refused naming kD
    EnergySwingUp(plant.params, kE=1.0, kD=d.kD_min * (1 + 1e-9), kP=1.0, kV=1.0)
    for kd in (d.kD_min, 0.5 * d.kD_min):
        with pytest.raises(pb.PendubotError, match="kD"):
            EnergySwingUp(plant.params, kE=1.0, kD=kd, kP=1.0, kV=1.0)


def test_the_gain_condition_holds_for_random_plants_with_the_default_margin():
    rng = np.random.default_rng(11)
    for _ in range(10):
        plant = pb.Pendubot(pb.PendubotParams.from_array(random_params(rng)))
        d = EnergySwingUp.design(plant, kE=2.5)
        assert d.kD > d.kD_min > 0


@pytest.mark.parametrize("gain", ["kE", "kD", "kP", "kV"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_gains_are_refused_naming_them(gain, bad):
    good = dict(kE=1.0, kD=10.0, kP=1.0, kV=1.0)
    with pytest.raises(pb.PendubotError, match=gain):
        EnergySwingUp(pb.PendubotParams(), **{**good, gain: bad})


def test_design_is_frozen_and_describes_its_gains():
    d = EnergySwingUp.design()
    with pytest.raises(AttributeError):
        d.kE = 2.0  # type: ignore[misc]
    text = d.describe()
    assert "kD_min" in text and f"{d.kP:g}" in text
    with pytest.raises(pb.PendubotError, match="plant"):
        EnergySwingUp.design("table 1")  # type: ignore[arg-type]
    with pytest.raises(pb.PendubotError, match="state"):
        d.torque([0.0, 1.0])
