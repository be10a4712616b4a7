"""The pieces a long compiled run is cut into: sized from the measured speed, within bounds."""

from __future__ import annotations

import numpy as np

import pendubot as pb
from pendubot.simulation.chunks import Chunks


def test_the_next_piece_is_sized_to_the_period_from_the_measured_speed(monkeypatch):
    import types

    import pendubot.simulation.chunks as chunks

    now = [100.0]  # a clock of the test's own: a sleep on a loaded machine oversleeps
    monkeypatch.setattr(chunks, "time", types.SimpleNamespace(perf_counter=lambda: now[0]))
    c = Chunks(1000, least=10, most=10**9, period=0.05)
    c.start()
    now[0] += 0.1  # 1000 steps took 0.1 s: 0.05 s is 500 steps
    c.done(1000)
    assert 400 <= c.size <= 500


def test_a_piece_grows_at_most_fourfold_and_stays_within_its_bounds():
    c = Chunks(1000, least=10, most=3000, period=1.0)
    c.start()
    c.done(1000)  # near-instant: grows, by 4 at most, then the upper bound
    assert c.size == 3000
    c = Chunks(5, least=10, most=100)
    assert c.size == 10


def test_a_run_in_many_pieces_has_the_bits_of_one_call(plant, ts, seven_step_pieces):
    """Pieces of 7 steps and the default pieces (one, here) agree exactly."""
    import pendubot.simulation.simulator as sim

    whole = pb.Simulator(plant, ts, dt=1e-4).run(0.05).result()
    pieces = seven_step_pieces(sim)
    run = pb.Simulator(plant, ts, dt=1e-4).run(0.05).result()
    assert len(pieces) > 70 and set(pieces[:-1]) == {7}
    assert np.array_equal(run.x, whole.x) and run.metrics() == whole.metrics()


def test_pieces_cover_the_steps_once_and_an_empty_range_is_one_empty_piece():
    c = Chunks(7, least=7, most=7)
    assert list(c.pieces(20)) == [(0, 7), (7, 14), (14, 20)]
    assert list(c.pieces(5, start=5)) == [(5, 5)]
