r"""Forward kinematics of the two links: where the elbow and the tip of link 2 are.

Angles as in ``corrections.md``, "Conventions": ``q1`` is link 1's angle from the horizontal,
``q2`` link 2's angle relative to link 1, so link 2's absolute angle is ``q1 + q2`` and the
upright point is ``q1 = pi/2, q2 = 0``. With the shoulder at the origin, ``x`` horizontal and
``y`` up (the heights that the potential energy of :mod:`pendubot.model.kernels` uses,
``V = (m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2)``)::

    elbow = l1 (cos q1, sin q1)
    tip   = elbow + l2 (cos(q1 + q2), sin(q1 + q2))

(the planar two-link arm: Spong, Hutchinson and Vidyasagar, *Robot Modeling and Control*,
2006, ch. 3, with link 1's angle measured from the horizontal ``x`` axis).
The paper's Table 1 gives no length of link 2, only ``lc2``; :func:`link2_length` takes
``params.l2`` where the parameters have it and otherwise ``2 lc2`` (a uniform link, centre
of mass at mid-length).
"""

from __future__ import annotations

import numpy as np

__all__ = ["forward_kinematics", "link2_length"]


def link2_length(params) -> float:
    """Length of link 2, elbow to tip [m]: ``params.l2`` if present, else ``2 params.lc2``.

    Parameters
    ----------
    params : PendubotParams
        Physical parameters (an optional ``l2`` field is used when it is set).

    Returns
    -------
    float
    """
    l2 = getattr(params, "l2", None)
    return float(l2) if l2 is not None else 2.0 * float(params.lc2)


def forward_kinematics(q1, q2, l1: float, l2: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the elbow and the tip (module docstring), shoulder at the origin.

    Parameters
    ----------
    q1, q2 : array_like, shape (n,) or scalars
        Shoulder angle from the horizontal and elbow angle relative to link 1 [rad].
    l1, l2 : float
        Lengths of link 1 (shoulder to elbow) and link 2 (elbow to tip) [m].

    Returns
    -------
    elbow, tip : ndarray, shape (n, 2) or (2,)
        ``(x, y)`` positions [m], ``y`` up.
    """
    q1 = np.asarray(q1, dtype=np.float64)
    q2 = np.asarray(q2, dtype=np.float64)
    a2 = q1 + q2
    elbow = np.stack([l1 * np.cos(q1), l1 * np.sin(q1)], axis=-1)
    tip = elbow + np.stack([l2 * np.cos(a2), l2 * np.sin(a2)], axis=-1)
    return elbow, tip
