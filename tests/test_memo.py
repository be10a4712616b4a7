"""The disk cache of designs (:mod:`pendubot._memo`): the same result, keyed on every input."""

from __future__ import annotations

import numpy as np
import pytest

import pendubot as pb
from pendubot import _memo
from pendubot.control.ts_fuzzy import TSFuzzyRegulator


@pytest.fixture
def design_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(_memo, "design_dir", lambda: tmp_path)
    return tmp_path


def _rule_arrays(ts: TSFuzzyRegulator) -> list[np.ndarray]:
    return [getattr(r, f) for r in ts.rules for f in ("A", "B", "K", "Pi", "Gamma", "L", "poles")]


def test_a_cached_design_is_the_computed_one_bit_for_bit(design_dir, monkeypatch):
    first = TSFuzzyRegulator.paper()
    assert len(list(design_dir.glob("*.pkl"))) == 1
    calls = []
    solve = TSFuzzyRegulator._rules.__wrapped__
    monkeypatch.setattr(TSFuzzyRegulator, "_rules", staticmethod(_memo.memoized(
        lambda *a: (a[0].params.as_array(), a[2]))(lambda *a: calls.append(1) or solve(*a))))
    # a different key function is a different key: computed (and stored) again
    TSFuzzyRegulator.paper()
    assert calls == [1]
    monkeypatch.undo()
    monkeypatch.setattr(_memo, "design_dir", lambda: design_dir)
    second = TSFuzzyRegulator.paper()
    for a, b in zip(_rule_arrays(first), _rule_arrays(second)):
        assert a.tobytes() == b.tobytes()
    assert first.law_params().tobytes() == second.law_params().tobytes()
    assert not second.law_params().flags.writeable  # built as a design is, not unpickled


def test_the_cache_is_keyed_on_the_inputs(design_dir):
    nominal = TSFuzzyRegulator.paper()
    heavier = TSFuzzyRegulator.paper(pb.Pendubot(pb.PendubotParams().scaled({"m2": 1.1})))
    weighted = TSFuzzyRegulator.paper(Q=[10.0, 100.0, 1.0, 1.0])
    faster = TSFuzzyRegulator.paper(reference=pb.Exosystem.sine(amplitude=1.0, omega=2.0))
    assert len(list(design_dir.glob("*.pkl"))) == 4
    for other in (heavier, weighted, faster):
        assert not np.array_equal(other.rules[2].K, nominal.rules[2].K) or not np.array_equal(
            other.rules[2].L, nominal.rules[2].L)
    again = TSFuzzyRegulator.paper(Q=[10.0, 100.0, 1.0, 1.0])
    assert np.array_equal(again.rules[2].K, weighted.rules[2].K)


def test_a_corrupt_entry_is_computed_again(design_dir):
    good = TSFuzzyRegulator.paper()
    (entry,) = design_dir.glob("*.pkl")
    entry.write_bytes(b"not a pickle")
    again = TSFuzzyRegulator.paper()
    assert again.law_params().tobytes() == good.law_params().tobytes()
    assert entry.read_bytes() != b"not a pickle"


def test_a_design_that_fails_is_not_cached(design_dir):
    with pytest.raises(pb.PendubotError, match="LQR weight Q"):
        TSFuzzyRegulator.paper(Q=[-1.0, 1.0, 1.0, 1.0])
    assert not list(design_dir.glob("*.pkl"))


def test_an_unwritable_cache_still_designs(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("")
    monkeypatch.setattr(_memo, "design_dir", lambda: blocked / "designs")
    assert TSFuzzyRegulator.paper().law_params().size


def test_the_exact_regulators_solve_is_cached_bit_for_bit(design_dir, monkeypatch):
    from pendubot.control import exact

    first = pb.ExactRegulator.paper()
    assert len(list(design_dir.glob("*.pkl"))) == 1
    searched = []
    monkeypatch.setattr(exact, "find_periodic_orbit", lambda *a, **k: searched.append(1))
    second = pb.ExactRegulator.paper()  # loaded: no orbit is searched for
    assert searched == []
    for a, b in ((first.law_params(), second.law_params()), (first.floquet, second.floquet),
                 (first.K_coeffs, second.K_coeffs), (first.P0, second.P0)):
        assert a.tobytes() == b.tobytes()
    assert not second.law_params().flags.writeable  # the compiled loops' signature
    monkeypatch.undo()
    monkeypatch.setattr(_memo, "design_dir", lambda: design_dir)
    softer = pb.ExactRegulator.paper(R=2.0 * exact.DEFAULT_LQR_R)
    assert len(list(design_dir.glob("*.pkl"))) == 2
    assert not np.array_equal(softer.K_coeffs, first.K_coeffs)
