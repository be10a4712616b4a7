"""Frames of the Pendubot for the environments: matplotlib, an Agg canvas or a window.

Link 1 (length ``l1``) from the shoulder at the origin at angle ``q1`` from the horizontal,
link 2 drawn with length ``l2 = 2 lc2`` (a uniform rod; the model has no ``l2``) at the
absolute angle ``q1 + q2``.  Track's reference is drawn as a faint link 2 at ``q1 + y_ref``.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import PendubotParams

__all__ = ["PendubotRenderer", "FRAME_SIZE"]

#: Width and height of an ``rgb_array`` frame [pixels].
FRAME_SIZE = 400
_DPI = 100


class PendubotRenderer:
    """Draw the two links; one figure reused for every frame.

    Parameters
    ----------
    human : bool
        A matplotlib window (``render_mode="human"``) instead of an off-screen Agg canvas.
    """

    def __init__(self, human: bool = False) -> None:
        size = FRAME_SIZE / _DPI
        if human:
            import matplotlib.pyplot as plt

            self._plt = plt
            self.fig = plt.figure(figsize=(size, size), dpi=_DPI)
            plt.ion()
            plt.show(block=False)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._plt = None
            self.fig = Figure(figsize=(size, size), dpi=_DPI)
            FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_aspect("equal")
        ax.axis("off")
        self.ax = ax
        (self._ghost,) = ax.plot([], [], lw=6, color="tab:green", alpha=0.3,
                                 solid_capstyle="round")
        (self._link1,) = ax.plot([], [], lw=8, color="tab:blue", solid_capstyle="round")
        (self._link2,) = ax.plot([], [], lw=6, color="tab:orange", solid_capstyle="round")
        (self._joints,) = ax.plot([], [], "o", color="black", ms=6)
        self._text = ax.text(0.03, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
        self._lengths: tuple[float, float] | None = None

    def draw(self, params: PendubotParams, q1: float, q2: float, t: float,
             y_ref: float | None = None) -> np.ndarray | None:
        """Draw the state; returns an ``(FRAME_SIZE, FRAME_SIZE, 3)`` uint8 frame (Agg) or
        ``None`` (window).

        Parameters
        ----------
        params : PendubotParams
            The plant (link lengths ``l1``, ``2 lc2`` [m]).
        q1, q2 : float
            Joint angles [rad].
        t : float
            Time [s], printed.
        y_ref : float, optional
            Track's reference for ``q2`` [rad].
        """
        l1, l2 = params.l1, 2.0 * params.lc2
        if self._lengths != (l1, l2):
            r = 1.1 * (l1 + l2)
            self.ax.set_xlim(-r, r)
            self.ax.set_ylim(-r, r)
            self._lengths = (l1, l2)
        ex, ey = l1 * math.cos(q1), l1 * math.sin(q1)
        tx, ty = ex + l2 * math.cos(q1 + q2), ey + l2 * math.sin(q1 + q2)
        self._link1.set_data([0.0, ex], [0.0, ey])
        self._link2.set_data([ex, tx], [ey, ty])
        self._joints.set_data([0.0, ex], [0.0, ey])
        label = f"t = {t:6.2f} s"
        if y_ref is not None:
            gx, gy = ex + l2 * math.cos(q1 + y_ref), ey + l2 * math.sin(q1 + y_ref)
            self._ghost.set_data([ex, gx], [ey, gy])
            label += f"\nq2 = {q2:+.3f}, y_ref = {y_ref:+.3f} rad"
        self._text.set_text(label)
        if self._plt is not None:
            self.fig.canvas.draw_idle()
            self.fig.canvas.flush_events()
            return None
        self.fig.canvas.draw()
        return np.array(self.fig.canvas.buffer_rgba())[:, :, :3]

    def close(self) -> None:
        """Close the window (if any)."""
        if self._plt is not None:
            self._plt.close(self.fig)
