"""Bad input through the public API: one PendubotError (a ValueError) naming the problem."""

from __future__ import annotations

import math

import pytest

import pendubot as pb


def _run(plant, design, **kwargs):
    return pb.simulate(plant, design, **{"duration": 0.01, "dt": 1e-3, **kwargs})


@pytest.mark.parametrize("kwargs,match", [
    ({"dt": 0.0}, "dt"),
    ({"dt": -1e-3}, "dt"),
    ({"dt": math.nan}, "dt"),
    ({"dt": "fast"}, "dt"),
    ({"dt": True}, "dt"),
    ({"duration": 0.0}, "duration"),
    ({"duration": -2.0}, "duration"),
    ({"duration": math.inf}, "duration"),
    ({"duration": True}, "duration"),
    ({"duration": 0.01, "dt": 0.02}, "longer than the duration"),
    ({"duration": 0.01, "dt": 0.003}, "not a whole number of steps"),
    ({"x0": (math.nan, 0, 0, 0)}, "x0.*finite"),
    ({"x0": (0, 0, math.inf, 0)}, "x0.*finite"),
    ({"x0": (0, 0, 0)}, "x0.*4"),
    ({"x0": (0, 0, 0, 0, 0)}, "x0.*4"),
    ({"x0": "sideways"}, "x0"),
    ({"method": "rk45"}, "method"),
    ({"method": None}, "method"),
    ({"record_every": 0}, "record_every"),
    ({"record_every": -3}, "record_every"),
    ({"record_every": 2.0}, "record_every"),
    ({"record_every": True}, "record_every"),
    ({"max_speed": 0.0}, "max_speed"),
    ({"max_speed": -1.0}, "max_speed"),
    ({"max_speed": True}, "max_speed"),
    ({"disturbance": 1.0}, "disturbance"),
])
def test_simulate_refuses_bad_scenario(plant, ts_paper, kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        _run(plant, ts_paper, **kwargs)


def test_errors_are_value_errors(plant, ts_paper):
    with pytest.raises(ValueError):
        _run(plant, ts_paper, dt=-1.0)


def test_simulate_refuses_wrong_objects(plant, ts_paper):
    with pytest.raises(pb.PendubotError, match="plant"):
        pb.simulate("pendubot", ts_paper)
    with pytest.raises(pb.PendubotError, match="controller"):
        pb.simulate(plant, object())


@pytest.mark.parametrize("field", ["m1", "m2"])
@pytest.mark.parametrize("value", [-0.5, 0.0])
def test_negative_masses_refused(field, value):
    with pytest.raises(pb.PendubotError, match=rf"parameter {field}\b.*> 0"):
        pb.Pendubot(pb.PendubotParams(**{field: value}))


@pytest.mark.parametrize("field", ["l1", "lc1", "lc2", "I1", "I2", "g"])
def test_negative_lengths_inertias_gravity_refused(field):
    with pytest.raises(pb.PendubotError, match=rf"parameter {field}\b"):
        pb.PendubotParams(**{field: -0.1})


def test_plant_needs_params():
    with pytest.raises(pb.PendubotError, match="PendubotParams"):
        pb.Pendubot({"m1": 1.0})


@pytest.mark.parametrize("kwargs,match", [
    ({"start": -1.0, "duration": 0.1, "amplitude": 1.0}, "start"),
    ({"start": 1.0, "duration": 0.0, "amplitude": 1.0}, "duration"),
    ({"start": 1.0, "duration": 0.1, "amplitude": math.nan}, "amplitude"),
])
def test_bad_torque_pulse_refused(kwargs, match):
    with pytest.raises(pb.PendubotError, match=match):
        pb.TorquePulse(**kwargs)


def test_linearisation_point_checked(plant):
    with pytest.raises(pb.PendubotError, match="linearisation point"):
        plant.linearize([0.0, math.nan, 0.0, 0.0])
    with pytest.raises(pb.PendubotError, match="operating point"):
        plant.linearize_with_gravity_feedforward([0.0, 0.0])
