"""Comparisons of batch runs with their single runs, shared by the batch and pack tests."""

from __future__ import annotations

import math


def same_metrics(a: dict, b: dict) -> bool:
    """Equal metric dicts, a nan equal to a nan (a run that diverged in its first half)."""
    same = lambda u, v: u == v or (isinstance(u, float) and isinstance(v, float)  # noqa: E731
                                   and math.isnan(u) and math.isnan(v))
    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
