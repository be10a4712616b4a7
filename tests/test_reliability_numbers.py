"""One reader for numbers and one for arrays: every class accepts and refuses the same values.

Property-based (Hypothesis) tests of :func:`pendubot.errors.number`, :func:`integer` and
:func:`array`, then the same refusals through every class that reads a user's number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pendubot as pb
from pendubot.analysis.scenario import Scenario
from pendubot.errors import PendubotError, array, integer, number
from pendubot.simulation import Disturbance, Imperfections
from pendubot.simulation.disturbance import TorquePulse

NOT_NUMBERS = st.one_of(
    st.text(max_size=8), st.booleans(), st.none(), st.binary(max_size=4),
    st.complex_numbers(allow_nan=False, allow_infinity=False).filter(lambda z: z.imag != 0),
    st.lists(st.floats(allow_nan=False), min_size=0, max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_number_returns_every_finite_float_unchanged(v):
    assert number("x", v) == v
    assert number("x", np.float64(v)) == v


@given(st.integers(min_value=-(2 ** 1000), max_value=2 ** 1000))
def test_number_reads_an_integer_as_its_float_or_refuses_one_too_large(v):
    try:
        as_float = float(v)
    except OverflowError:
        with pytest.raises(PendubotError, match="finite number"):
            number("x", v)
    else:
        assert number("x", v) == as_float


@given(NOT_NUMBERS)
def test_number_refuses_everything_that_is_not_a_real_number(v):
    with pytest.raises(PendubotError, match="^x must be"):
        number("x", v)


@given(st.sampled_from([math.nan, math.inf, -math.inf]))
def test_number_refuses_nan_and_infinities_unless_inf_allowed(v):
    with pytest.raises(PendubotError, match="finite"):
        number("x", v)
    if v == math.inf:
        assert number("x", v, allow_inf=True) == math.inf
    else:
        with pytest.raises(PendubotError):
            number("x", v, allow_inf=True)


@given(st.floats(allow_nan=False, allow_infinity=False), st.floats(allow_nan=False,
                                                                    allow_infinity=False))
def test_number_bounds_are_exact(v, lo):
    if v >= lo:
        assert number("x", v, minimum=lo) == v
    else:
        with pytest.raises(PendubotError, match=">="):
            number("x", v, minimum=lo)
    if v > 0:
        assert number("x", v, positive=True) == v
    else:
        with pytest.raises(PendubotError, match="> 0"):
            number("x", v, positive=True)


@given(st.integers())
def test_integer_accepts_python_and_numpy_integers(v):
    assert integer("n", v) == v
    if -(2 ** 63) <= v < 2 ** 63:
        assert integer("n", np.int64(v)) == v


@given(st.one_of(st.floats(), NOT_NUMBERS))
def test_integer_refuses_floats_bools_and_text(v):
    with pytest.raises(PendubotError, match="whole number"):
        integer("n", v)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=4, max_size=4))
def test_array_reads_real_lists_exactly(vals):
    out = array("x0", vals, shape=(4,))
    assert out.dtype == np.float64 and out.tolist() == vals


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=3, max_size=3),
       st.one_of(st.text(max_size=3), st.booleans(), st.none(),
                 st.complex_numbers(allow_nan=False, allow_infinity=False)
                 .filter(lambda z: z.imag != 0)))
def test_array_refuses_a_non_real_entry_anywhere(vals, bad):
    for pos in range(4):
        entries = list(vals)
        entries.insert(pos, bad)
        with pytest.raises(PendubotError, match="^x0"):
            array("x0", entries, shape=(4,))


@given(st.integers(min_value=0, max_value=7))
def test_array_refuses_a_wrong_shape_naming_it(n):
    if n == 4:
        return
    with pytest.raises(PendubotError, match=r"shape \(4,\)"):
        array("x0", [0.0] * n, shape=(4,))


def test_array_refuses_nan_ragged_and_text():
    for bad in ([0, 0, math.nan, 0], [[1, 2], [3]], "abcd", None, [1, 2, "3", 4]):
        with pytest.raises(PendubotError):
            array("x0", bad, shape=(4,))


# -- the same refusals through every class ------------------------------------------------------

READERS = {
    "PendubotParams(m1=...)": lambda v: pb.PendubotParams(m1=v),
    "Imperfections(torque_limit=...)": lambda v: Imperfections(torque_limit=v),
    "Imperfections(actuator_lag=...)": lambda v: Imperfections(actuator_lag=v),
    "Imperfections(viscous_friction=...)": lambda v: Imperfections(viscous_friction=v),
    "TorquePulse(amplitude=...)": lambda v: TorquePulse(1.0, 0.1, v),
    "Disturbance.paper(amplitude=...)": lambda v: Disturbance.paper(amplitude=v),
    "Scenario(duration=...)": lambda v: Scenario(duration=v, dt=1e-3),
    "Scenario(amplitude=...)": lambda v: Scenario(duration=1.0, dt=1e-3, amplitude=v),
    "Exosystem.sine(amplitude=...)": lambda v: pb.Exosystem.sine(v),
    "SlidingModeController(c=...)": lambda v: pb.SlidingModeController.paper(c=v),
    "SlidingModeController(rho=...)": lambda v: pb.SlidingModeController.paper(rho=v),
    "simulate(dt=...)": lambda v: pb.simulate(pb.Pendubot(), pb.SlidingModeController.paper(),
                                              duration=0.01, dt=v),
}


@pytest.mark.parametrize("reader", list(READERS))
@pytest.mark.parametrize("bad", ["5", "1e-3", True, None, 1 + 2j, 10 ** 400, math.nan],
                         ids=["str", "str-sci", "bool", "None", "complex", "1e400", "nan"])
def test_every_class_refuses_the_same_non_numbers(reader, bad):
    with pytest.raises(PendubotError):
        READERS[reader](bad)


@settings(max_examples=30, deadline=None)
@given(st.text(min_size=1, max_size=6))
def test_no_class_takes_text_for_a_number(text):
    for name in ("PendubotParams(m1=...)", "Imperfections(torque_limit=...)",
                 "SlidingModeController(c=...)", "TorquePulse(amplitude=...)"):
        with pytest.raises(PendubotError):
            READERS[name](text)


def test_a_complex_or_bool_initial_state_is_refused_not_cut():
    plant, smc = pb.Pendubot(), pb.SlidingModeController.paper()
    for x0 in ([1.5 + 1e-3j, 0, 0, 0], np.array([1.5, 0, 0, 0], dtype=complex),
               [True, 0, 0, 0], ["1.5", 0, 0, 0]):
        with pytest.raises(PendubotError, match="initial state x0"):
            pb.simulate(plant, smc, duration=0.01, dt=1e-3, x0=x0)


def test_seeds_and_counts_are_whole_numbers_everywhere():
    for bad in (1.0, "1", True):
        with pytest.raises(PendubotError, match="seed"):
            Imperfections(seed=bad)
        with pytest.raises(PendubotError, match="encoder counts"):
            Imperfections(encoder_counts=bad)
        with pytest.raises(PendubotError, match="record_every"):
            pb.simulate(pb.Pendubot(), pb.SlidingModeController.paper(), duration=0.01,
                        dt=1e-3, record_every=bad)
