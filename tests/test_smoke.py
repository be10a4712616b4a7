"""The paper scenario end to end through the public API (short runs)."""

import math

import pendubot as pb


def test_ts_tracks_on_a_short_run():
    plant = pb.Pendubot()
    ts = pb.TSFuzzyRegulator.paper(plant)
    res = pb.simulate(plant, ts, duration=2.0)
    m = res.metrics()
    assert m["status"] == "ok"
    assert m["mean_abs_error"] < 0.13
    assert res.x.shape == (40001, 4)
    assert math.isclose(res.t[-1], 2.0)
