"""Comparisons of batch runs with their single runs, shared by the batch and pack tests."""

from __future__ import annotations

import math


def same_metrics(a: dict, b: dict) -> bool:
    """Equal metric dicts, a nan equal to a nan (a run that diverged in its first half)."""
    same = lambda u, v: u == v or (isinstance(u, float) and isinstance(v, float)  # noqa: E731
                                   and math.isnan(u) and math.isnan(v))
    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def assert_packs_equal_one_by_one(plants, controller, **kwargs) -> None:
    """A batch in lockstep packs gives the metrics of the same batch run by run, bit for bit
    (``kwargs`` go to both :func:`pendubot.simulate_batch` calls)."""
    import numpy as np

    import pendubot as pb

    packed = pb.simulate_batch(plants, controller, lockstep=True, **kwargs)
    one = pb.simulate_batch(plants, controller, lockstep=False, **kwargs)
    assert packed.lockstep and not one.lockstep
    for k in packed.metrics:
        np.testing.assert_array_equal(packed.metrics[k], one.metrics[k])
