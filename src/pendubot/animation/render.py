r"""Animations of closed-loop runs, drawn from Result objects only.

One panel per run: the two links to scale (:func:`pendubot.model.forward_kinematics`; link 2's
length from :func:`pendubot.model.link2_length`), link 2's reference pose as a dashed ghost
(where ``q2 = y_ref`` would put it, link 1 where it is), a trail of the tip, the time, the
applied torque as a bar, and plots of ``q2`` with ``y_ref`` and of ``tau`` that grow with
the animation.  Several runs (a mapping ``name -> Result``) are drawn side by side on one
clock.

Frames are sampled by *time*: frame ``i`` shows simulated time ``t_i = start + i speed / fps``
(``i = 0 .. n-1``, ``n = floor((end - start) fps / speed)``, so that at ``speed = 1`` the
animation plays in real time) and each run's last recorded state at or before ``t_i``.  The
animation ends at the end of the run, or at ``diverged_at`` for a run that diverged; then one
more frame, at the divergence, shows the label "diverged at t = ... s" (held for
``HOLD_SECONDS`` in a GIF).  In a side-by-side animation a run that ends before the others
stays on its last state (with its label).

GIFs are written by Pillow (matplotlib's ``PillowWriter``) with per-frame delays in the GIF's
10 ms units chosen so that the delays add up to real time (a constant ``1000 / fps`` ms would
be rounded down by the format); MP4s (H.264) by the ffmpeg binary that the ``imageio-ffmpeg``
dependency ships (``imageio_ffmpeg.get_ffmpeg_exe``).  Files are written through a temporary
file and renamed (:func:`pendubot.io.temporary_file`).  The frames are drawn by updating the
artists' data (no re-plotting) and blitted: the static figure is rendered once, and each
frame draws only the moving artists over a copy of it (``FigureCanvasAgg.restore_region``,
``Figure.draw_artist``), into matplotlib's writers.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence, Union

import matplotlib
import numpy as np
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from PIL import Image

from ..errors import PendubotError, require_number, require_positive
from ..io import temporary_file
from ..model import PendubotParams, forward_kinematics, link2_length
from ..plots.compare import controller_color
from ..plots.figures import _STYLE, CONTROLLER_LABELS, envelope
from ..simulation.result import Result

__all__ = ["animate", "build_animation", "frame_times", "PendubotAnimation", "ArmPanel",
           "AnimationFile", "check_path", "check_rate", "FORMATS", "HOLD_SECONDS", "MAX_FRAMES", "MAX_FPS"]

#: File suffixes and their formats.
FORMATS = {".gif": "gif", ".mp4": "mp4"}
#: Real time the last frame of a diverged run is held in a GIF [s].
HOLD_SECONDS = 1.0
#: Upper bound on the frame count (a safeguard against, e.g., ``speed = 1e-6``).
MAX_FRAMES = 20000
#: Highest frame rate (a GIF delay is a whole number of 10 ms).
MAX_FPS = 100.0
#: Trail of the tip: the last this many seconds of simulated time.
TRAIL_SECONDS = 1.0
#: Points kept per curve of the side plots (:func:`pendubot.plots.figures.envelope`).
SIDE_POINTS = 1500
_TRAIL_POINTS = 120
_REF_COLOR = "#000000"
_GHOST_COLOR = "#888888"
_DIVERGED_COLOR = "#C00000"

Results = Union[Result, Mapping[str, Result]]


@dataclass(frozen=True)
class AnimationFile:
    """What :func:`animate` wrote.

    Attributes
    ----------
    path : Path
        The file.
    frames : int
        Number of frames.
    fps : float
        Frame rate [1/s].
    speed : float
        Simulated seconds per real second.
    start, end : float
        Simulated time of the first frame and where the animation ends [s].
    size_bytes : int
        File size [bytes].
    render_seconds : float
        Wall time of drawing and encoding [s].
    """

    path: Path
    frames: int
    fps: float
    speed: float
    start: float
    end: float
    size_bytes: int
    render_seconds: float


def _check_result(res: Result, name: str) -> None:
    if not isinstance(res, Result):
        raise PendubotError(f"animations are drawn from Result objects, got "
                            f"{type(res).__name__} for {name}")
    if res.t.size < 1:
        raise PendubotError(f"run {name} has no recorded samples to animate")


def _run_end(res: Result) -> float:
    """Where the run's animation ends [s]: ``diverged_at`` or the planned duration."""
    if res.diverged_at is not None:
        return float(res.diverged_at)
    d = res.config.get("duration")
    return float(d) if d is not None else float(res.t[-1])


def check_rate(fps, speed) -> tuple[float, float]:
    """``(fps, speed)`` as floats after checking them: ``0 < fps <= MAX_FPS``, ``speed > 0``."""
    fps = require_positive("fps", fps)
    if fps > MAX_FPS:
        raise PendubotError(f"fps must be <= {MAX_FPS:g}, got {fps:g}")
    return fps, require_positive("speed", speed)


def frame_times(results: Results, fps: float = 30.0, speed: float = 1.0, *,
                start: float = 0.0, stop: float | None = None) -> tuple[np.ndarray, bool]:
    """Simulated times of the frames (module docstring).

    Parameters
    ----------
    results : Result or mapping of str to Result
    fps : float
        Frames per second of the file, in (0, ``MAX_FPS``].
    speed : float
        Simulated seconds per real second (> 0).
    start : float
        Simulated time of the first frame [s].
    stop : float, optional
        End the animation here [s] if the runs last longer.

    Returns
    -------
    times : ndarray, shape (n,)
        ``start + i speed / fps`` for ``i = 0 .. floor((end - start) fps / speed) - 1``, then,
        if the animation ends at a divergence, ``end`` itself.
    at_divergence : bool
        True if the animation ends at a divergence (the extra last frame).
    """
    runs = _as_mapping(results)
    fps, speed = check_rate(fps, speed)
    start = require_number("start", start, minimum=0.0)
    ends = {name: _run_end(r) for name, r in runs.items()}
    end = max(ends.values())
    at_div = any(runs[n].diverged_at is not None and ends[n] == end for n in runs)
    if stop is not None:
        stop = require_number("stop", stop)
        if stop <= start:
            raise PendubotError(f"stop must be > start = {start:g}, got {stop:g}")
        if stop < end:
            end, at_div = stop, False
    if start > end or (start == end and not at_div):
        raise PendubotError(f"start = {start:g} s is not before the end of the run(s), "
                            f"{end:g} s")
    n = int(math.floor((end - start) * fps / speed + 1e-9))
    n = max(n, 0 if at_div else 1)
    if n + at_div > MAX_FRAMES:
        raise PendubotError(f"{n + at_div} frames (duration {end - start:g} s x fps {fps:g} / "
                            f"speed {speed:g}) exceed the limit of {MAX_FRAMES}; lower fps or "
                            "raise speed")
    times = start + np.arange(n) * (speed / fps)
    if at_div:
        times = np.append(times, end)
    return times, at_div


def _as_mapping(results: Results) -> dict[str, Result]:
    if isinstance(results, Result):
        runs = {str(results.config.get("controller", "run")): results}
    elif isinstance(results, Mapping):
        runs = {str(k): v for k, v in results.items()}
        if not runs:
            raise PendubotError("no results to animate")
    else:
        raise PendubotError(f"animate takes a Result or a mapping name -> Result, got "
                            f"{type(results).__name__}")
    for name, r in runs.items():
        _check_result(r, name)
    return runs


def _robust_limits(*arrays: np.ndarray, pad: float = 0.1) -> tuple[float, float]:
    """Axis limits covering 99 % of the finite values (a blow-up at the end stays off-scale)."""
    vals = np.concatenate([a[np.isfinite(a)] for a in arrays])
    if vals.size == 0:
        return -1.0, 1.0
    lo, hi = np.percentile(vals, [0.5, 99.5])
    span = hi - lo
    if span <= 1e-12:
        span = max(abs(hi), 1.0)
    return float(lo - pad * span), float(hi + pad * span)


class ArmPanel:
    """The artists of one run (arm axes, ``q2``/``y_ref`` axes, ``tau`` axes).

    Attributes (matplotlib artists, updated by :meth:`update`)
    ----------------------------------------------------------
    link1, link2 : Line2D
        Shoulder to elbow and elbow to tip (2 points each) [m].
    ghost : Line2D
        Link 2 at ``q2 = y_ref`` (elbow to ghost tip) [m].
    trail : Line2D
        Recorded tip positions over the last ``trail_seconds`` [m].
    time_text, tau_text, diverged_text : Text
    tau_bar : Rectangle
        Width ``tau / tau_scale`` times the arm's reach (clipped to it).
    q2_line, ref_line, tau_line : Line2D
        The side plots up to the frame's time.
    """

    def __init__(self, fig: Figure, ax_arm, ax_q2, ax_tau, res: Result, title: str,
                 color: str, t0: float, t1: float, trail_seconds: float | None,
                 speed: float, frame_step: float, legend: bool = True) -> None:
        self.result = res
        params = PendubotParams.from_mapping(res.config["plant_params"]) \
            if "plant_params" in res.config else PendubotParams()
        self.l1, self.l2 = float(params.l1), link2_length(params)
        self.end = _run_end(res)
        self.diverged = res.diverged_at is not None
        self.trail_seconds = trail_seconds
        self.speed = speed
        # enough decimals that the clock changes from frame to frame
        self._digits = max(2, math.ceil(-math.log10(frame_step))) if frame_step > 0 else 2
        t = res.t
        finite = np.all(np.isfinite(res.x[:, :2]), axis=1)
        idx = np.where(finite, np.arange(t.size), -1)
        self._last_finite = np.maximum.accumulate(idx)  # last finite row at or before k
        self._t = t
        q1, q2 = res.x[:, 0], res.x[:, 1]
        self._elbow, self._tip = forward_kinematics(q1, q2, self.l1, self.l2)
        _, self._ghost_tip = forward_kinematics(q1, res.y_ref, self.l1, self.l2)
        reach = self.l1 + self.l2
        self.reach = reach

        # arm
        ax_arm.set_aspect("equal")
        ax_arm.set_xlim(-1.12 * reach, 1.12 * reach)
        ax_arm.set_ylim(-1.12 * reach, 1.42 * reach)
        ax_arm.set_xticks([])
        ax_arm.set_yticks([])
        ax_arm.grid(False)
        ax_arm.set_title(title)
        ax_arm.plot([-0.06 * reach, 0.06 * reach], [0, 0], color="k", lw=3, solid_capstyle="butt")
        self.trail, = ax_arm.plot([], [], color=color, lw=0.8, alpha=0.45)
        self.ghost, = ax_arm.plot([], [], color=_GHOST_COLOR, lw=2.5, ls="--", alpha=0.8)
        self.link1, = ax_arm.plot([], [], color="#333333", lw=4, marker="o", ms=5,
                                  solid_capstyle="round")
        self.link2, = ax_arm.plot([], [], color=color, lw=4, marker="o", ms=4,
                                  solid_capstyle="round")
        self.time_text = ax_arm.text(0.03, 0.97, "", transform=ax_arm.transAxes, ha="left",
                                     va="top")
        self.diverged_text = ax_arm.text(0.5, 0.11, "", transform=ax_arm.transAxes,
                                         ha="center", va="bottom", color=_DIVERGED_COLOR,
                                         fontweight="bold")
        # torque bar, above the arm's reach
        sel = (t >= t0) & (t <= t1)
        tau_w = res.tau[sel] if np.any(sel) else res.tau
        tau_fin = np.abs(tau_w[np.isfinite(tau_w)])
        self.tau_scale = float(np.percentile(tau_fin, 99.5)) if tau_fin.size else 1.0
        if not self.tau_scale > 0:
            self.tau_scale = 1.0
        y_bar, h_bar = 1.1 * reach, 0.08 * reach
        ax_arm.add_patch(Rectangle((-reach, y_bar - h_bar / 2), 2 * reach, h_bar, fill=False,
                                   ec="#BBBBBB", lw=0.6))
        ax_arm.plot([0, 0], [y_bar - h_bar, y_bar + h_bar], color="k", lw=0.8)
        self.tau_bar = Rectangle((0, y_bar - h_bar / 2), 0.0, h_bar, color=color, alpha=0.85)
        ax_arm.add_patch(self.tau_bar)
        self.tau_text = ax_arm.text(0.97, 0.03, "", transform=ax_arm.transAxes, ha="right",
                                    va="bottom")

        # side plots, thinned over the animated window (extremes kept)
        stop_t = min(t1, self.end)
        w = (t >= t0) & (t <= stop_t + 1e-12)
        if not np.any(w):
            w = np.zeros(t.size, dtype=bool)
            w[self.row(t0)] = True
        tw = t[w]
        self._tq, self._q2 = envelope(tw, q2[w], SIDE_POINTS)
        self._tr, self._ref = envelope(tw, res.y_ref[w], SIDE_POINTS)
        self._tt, self._tau = envelope(tw, res.tau[w], SIDE_POINTS)
        ax_q2.plot([], [])  # keep the colour cycle out of it
        self.ref_line, = ax_q2.plot([], [], color=_REF_COLOR, ls="--", lw=0.9, label="y_ref")
        self.q2_line, = ax_q2.plot([], [], color=color, lw=1.1, label="q2")
        ax_q2.set_xlim(t0, t1)
        ax_q2.set_ylim(*_robust_limits(q2[w], res.y_ref[w]))
        ax_q2.set_ylabel("q2, y_ref [rad]")
        if legend:
            ax_q2.legend(loc="upper right", ncols=2, frameon=False)
        self.tau_line, = ax_tau.plot([], [], color=color, lw=0.9)
        ax_tau.set_xlim(t0, t1)
        ax_tau.set_ylim(*_robust_limits(res.tau[w]))
        ax_tau.set_ylabel("tau [N m]")
        ax_tau.set_xlabel("t [s]")
        if self.diverged:
            for ax in (ax_q2, ax_tau):
                ax.axvline(self.end, color=_DIVERGED_COLOR, lw=0.8, ls=":")

    def row(self, t: float) -> int:
        """Index of the last recorded row at or before ``min(t, end)`` whose angles are finite."""
        tt = min(float(t), self.end)
        k = int(np.searchsorted(self._t, tt + 1e-9 * max(1.0, abs(tt)), side="right")) - 1
        k = max(k, 0)
        k = int(self._last_finite[k])
        return max(k, 0)

    def update(self, t: float) -> list:
        """Show simulated time ``t``; returns the changed artists."""
        k = self.row(t)
        (ex, ey), (tx, ty), (gx, gy) = self._elbow[k], self._tip[k], self._ghost_tip[k]
        self.link1.set_data([0.0, ex], [0.0, ey])
        self.link2.set_data([ex, tx], [ey, ty])
        self.ghost.set_data([ex, gx], [ey, gy])
        if self.trail_seconds:
            tk = self._t[k]
            j = int(np.searchsorted(self._t, tk - self.trail_seconds, side="left"))
            step = max(1, (k + 1 - j) // _TRAIL_POINTS)
            rows = np.arange(k, j - 1, -step)[::-1]  # thinned, always ending at the tip
            self.trail.set_data(self._tip[rows, 0], self._tip[rows, 1])
        shown = min(float(t), self.end)
        label = f"t = {shown:.{self._digits}f} s" + ("" if self.speed == 1.0
                                                     else f"  (x{self.speed:g})")
        self.time_text.set_text(label)
        tau = float(self.result.tau[k])
        frac = float(np.clip(tau / self.tau_scale, -1.0, 1.0)) if math.isfinite(tau) else 0.0
        self.tau_bar.set_width(frac * self.reach)
        self.tau_text.set_text(f"tau = {tau:+.2f} N m")
        ended = self.diverged and float(t) >= self.end - 1e-12
        self.diverged_text.set_text(f"diverged at t = {self.end:.4g} s" if ended else "")
        for line, tt, yy in ((self.q2_line, self._tq, self._q2),
                             (self.ref_line, self._tr, self._ref),
                             (self.tau_line, self._tt, self._tau)):
            n = int(np.searchsorted(tt, shown + 1e-9, side="right"))
            line.set_data(tt[:n], yy[:n])
        return [self.link1, self.link2, self.ghost, self.trail, self.time_text, self.tau_bar,
                self.tau_text, self.diverged_text, self.q2_line, self.ref_line, self.tau_line]


class PendubotAnimation:
    """A figure with one :class:`ArmPanel` per run and the frame times; :meth:`save` writes it.

    Build it with :func:`build_animation`.

    Attributes
    ----------
    figure : Figure
    panels : tuple of ArmPanel
    times : ndarray, shape (n,)
        Simulated time of each frame [s].
    fps, speed : float
    at_divergence : bool
        The last frame is the divergence (held ``HOLD_SECONDS`` in a GIF).
    """

    def __init__(self, figure: Figure, panels: Sequence[ArmPanel], times: np.ndarray,
                 fps: float, speed: float, at_divergence: bool) -> None:
        self.figure = figure
        self.panels = tuple(panels)
        self.times = times
        self.fps = fps
        self.speed = speed
        self.at_divergence = at_divergence

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.times.size)

    def draw(self, i: int) -> list:
        """Update every panel's artists to frame ``i``; returns them."""
        t = float(self.times[i])
        return [a for p in self.panels for a in p.update(t)]

    def gif_delays(self) -> list[int]:
        """Per-frame GIF delays [ms], multiples of 10 that add up to real time."""
        n = self.n_frames
        ends = np.round(np.arange(1, n + 1) * (100.0 / self.fps)).astype(np.int64) * 10
        delays = np.diff(np.concatenate([[0], ends]))
        delays = np.maximum(delays, 10)
        if self.at_divergence:
            delays[-1] += int(round(HOLD_SECONDS * 100)) * 10
        return [int(d) for d in delays]

    def save(self, path: str | os.PathLike, *, dpi: float = 100.0) -> AnimationFile:
        """Write the animation to ``path`` (``.gif`` or ``.mp4``) atomically.

        Parameters
        ----------
        path : path-like
            Destination; its suffix picks the format (``FORMATS``).
        dpi : float
            Pixels per inch of the figure.

        Returns
        -------
        AnimationFile
        """
        path, fmt = check_path(path)
        dpi = require_positive("dpi", dpi)
        path.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with temporary_file(path, suffix=path.suffix.lower()) as tmp:
            if fmt == "gif":
                self._write(_GifWriter(self.fps, self.gif_delays()), tmp, dpi)
            else:
                import imageio_ffmpeg

                with matplotlib.rc_context({"animation.ffmpeg_path":
                                            imageio_ffmpeg.get_ffmpeg_exe()}):
                    writer = _FFMpegWriter(fps=self.fps, codec="h264", bitrate=-1,
                                           extra_args=["-pix_fmt", "yuv420p", "-crf", "23",
                                                       "-preset", "veryfast"])
                    self._write(writer, tmp, dpi)
        elapsed = time.perf_counter() - t0
        return AnimationFile(path=path, frames=self.n_frames, fps=self.fps, speed=self.speed,
                             start=float(self.times[0]),
                             end=float(self.times[-1] if self.at_divergence
                                       else self.times[-1] + self.speed / self.fps),
                             size_bytes=path.stat().st_size, render_seconds=elapsed)

    def _write(self, writer: "_GifWriter | _FFMpegWriter", outfile: Path, dpi: float) -> None:
        """Blit every frame into ``writer``: the static figure is rendered once, then per frame
        only the moving artists are drawn over a copy of it."""
        fig = self.figure
        canvas = FigureCanvasAgg(fig)
        moving = self.draw(0)
        for a in moving:
            a.set_animated(True)
        try:
            with writer.saving(fig, str(outfile), dpi):  # may round the size (H.264)
                fig.set_dpi(dpi)
                canvas.draw()  # everything but the moving artists
                background = canvas.copy_from_bbox(fig.bbox)

                def frame(i: int) -> np.ndarray:
                    canvas.restore_region(background)
                    for a in self.draw(i):
                        fig.draw_artist(a)
                    return np.asarray(canvas.buffer_rgba())

                writer.prepare(frame, self.n_frames)
                for i in range(self.n_frames):
                    writer.add(frame(i))
        finally:
            for a in moving:
                a.set_animated(False)


class _GifWriter(PillowWriter):
    """matplotlib's PillowWriter fed with blitted frames, one palette for all frames and the
    per-frame delays of ``PendubotAnimation.gif_delays``."""

    def __init__(self, fps: float, delays: list[int]) -> None:
        super().__init__(fps=fps)
        self._delays = delays
        self._palette = None

    def prepare(self, frame, n: int) -> None:
        """The palette, from the first and the last frame (the last has every curve and, for
        a diverged run, the label): with one palette, unchanged pixels stay unchanged and
        Pillow stores only the part of each frame that differs from the one before."""
        first = Image.fromarray(frame(0)).convert("RGB")
        last = Image.fromarray(frame(n - 1)).convert("RGB")
        both = Image.new("RGB", (first.width * 2, first.height), "white")
        both.paste(first, (0, 0))
        both.paste(last, (first.width, 0))
        self._palette = both.quantize(colors=128, method=Image.Quantize.FASTOCTREE,
                                      dither=Image.Dither.NONE)

    def add(self, rgba: np.ndarray) -> None:
        """Append one frame, shape (height, width, 4), uint8."""
        im = Image.fromarray(rgba).convert("RGB")
        self._frames.append(im.quantize(palette=self._palette, dither=Image.Dither.NONE))

    def grab_frame(self, **savefig_kwargs) -> None:  # pragma: no cover - not used
        raise NotImplementedError("frames are added with add()")

    def finish(self) -> None:
        frames = self._frames
        if len(frames) != len(self._delays):  # pragma: no cover - a bug, not bad input
            raise RuntimeError(f"{len(frames)} frames for {len(self._delays)} delays")
        frames[0].save(self.outfile, save_all=True, append_images=frames[1:],
                       duration=self._delays, loop=0, optimize=True, disposal=1)


class _FFMpegWriter(FFMpegWriter):
    """matplotlib's FFMpegWriter fed with blitted RGBA frames."""

    def prepare(self, frame, n: int) -> None:
        """Nothing to prepare (the GIF writer's palette)."""

    def add(self, rgba: np.ndarray) -> None:
        """Pipe one frame, shape (height, width, 4), uint8, to ffmpeg."""
        h, w = rgba.shape[:2]
        if (w, h) != tuple(self.frame_size):  # pragma: no cover - a bug, not bad input
            raise RuntimeError(f"frame of {w}x{h} pixels for a {self.frame_size} video")
        self._proc.stdin.write(rgba.tobytes())

    def grab_frame(self, **savefig_kwargs) -> None:  # pragma: no cover - not used
        raise NotImplementedError("frames are added with add()")


def check_path(path) -> tuple[Path, str]:
    """``(path, format)`` after checking that the suffix is one of ``FORMATS`` and that
    ``path`` is not a directory."""
    try:
        path = Path(path)
    except TypeError:
        raise PendubotError(f"animation path must be a file name, got {path!r}") from None
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise PendubotError(f"animation file {path} must end in "
                            f"{' or '.join(FORMATS)} (got {path.suffix or 'no suffix'!r})")
    if path.is_dir():
        raise PendubotError(f"animation path {path} is a directory")
    if path.parent.exists() and not path.parent.is_dir():
        raise PendubotError(f"{path.parent} is not a directory")
    return path, fmt


def _title(name: str, res: Result, single: bool) -> str:
    ctrl = str(res.config.get("controller", name))
    label = CONTROLLER_LABELS.get(ctrl, ctrl) if single else name
    return label


def build_animation(results: Results, *, fps: float = 30.0, speed: float = 1.0,
                    trail: bool = True, trail_seconds: float = TRAIL_SECONDS,
                    start: float = 0.0, stop: float | None = None,
                    panel_width: float | None = None) -> PendubotAnimation:
    """The figure and frames of :func:`animate` (not yet written).

    Parameters
    ----------
    results : Result or mapping of str to Result
        One run, or several drawn side by side (titled by their keys).
    fps, speed, start, stop
        As :func:`frame_times`.
    trail : bool
        Draw the tip's trail over the last ``trail_seconds`` of simulated time.
    panel_width : float, optional
        Width of one run's panel [in] (default 7 for one run, 2.6 each side by side).

    Returns
    -------
    PendubotAnimation
    """
    runs = _as_mapping(results)
    times, at_div = frame_times(runs, fps, speed, start=start, stop=stop)
    fps, speed = check_rate(fps, speed)
    trail_s = require_positive("trail_seconds", trail_seconds) if trail else None
    t0 = float(times[0])
    t1 = float(times[-1] if at_div else times[-1] + speed / fps)
    single = len(runs) == 1
    with matplotlib.rc_context({**_STYLE, "font.size": 8, "axes.titlesize": 9,
                                "axes.labelsize": 8, "legend.fontsize": 7}):
        if single:
            w = 7.0 if panel_width is None else require_positive("panel_width", panel_width)
            fig = Figure(figsize=(w, w * 0.5), layout="constrained")
            gs = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
            layout = [(fig.add_subplot(gs[:, 0]), fig.add_subplot(gs[0, 1]),
                       fig.add_subplot(gs[1, 1]))]
            layout[0][1].sharex(layout[0][2])
        else:
            n = len(runs)
            w = 2.6 if panel_width is None else require_positive("panel_width", panel_width)
            fig = Figure(figsize=(w * n, w * 1.9), layout="constrained")
            gs = fig.add_gridspec(3, n, height_ratios=(1.9, 1.0, 1.0))
            layout = [(fig.add_subplot(gs[0, j]), fig.add_subplot(gs[1, j]),
                       fig.add_subplot(gs[2, j])) for j in range(n)]
        panels = []
        for k, ((name, res), (a_arm, a_q2, a_tau)) in enumerate(zip(runs.items(), layout)):
            ctrl = str(res.config.get("controller", name))
            panels.append(ArmPanel(fig, a_arm, a_q2, a_tau, res, _title(name, res, single),
                                   controller_color(ctrl, k), t0, t1, trail_s, speed,
                                   speed / fps, legend=k == 0))
        anim = PendubotAnimation(fig, panels, times, fps, speed, at_div)
        anim.draw(anim.n_frames - 1)  # the fullest frame sets the layout...
        fig.draw_without_rendering()
        fig.set_layout_engine("none")  # ...which is then frozen: no layout pass per frame
        anim.draw(0)
    return anim


def animate(results: Results, path: str | os.PathLike, *, fps: float = 30.0,
            speed: float = 1.0, trail: bool = True, start: float = 0.0,
            stop: float | None = None, dpi: float = 100.0,
            panel_width: float | None = None) -> AnimationFile:
    """Write an animation of one run, or of several side by side, to a GIF or an MP4.

    Parameters
    ----------
    results : Result or mapping of str to Result
        A run (e.g. :func:`pendubot.simulate`'s, or :meth:`pendubot.Result.read` of a
        ``pendubot simulate`` output), or several, drawn side by side on one clock.
    path : path-like
        ``FILE.gif`` (Pillow) or ``FILE.mp4`` (H.264 through imageio-ffmpeg's ffmpeg); written
        atomically.
    fps : float
        Frames per second, in (0, 100].
    speed : float
        Simulated seconds per real second; 1.0 is real time: ``(end - start) fps / speed``
        frames.
    trail : bool
        Draw a trail of the tip (the last second of simulated time).
    start, stop : float
        Window of simulated time [s] (default: the whole run, up to a divergence).
    dpi : float
        Pixels per inch.
    panel_width : float, optional
        Width of a run's panel [in].

    Returns
    -------
    AnimationFile
        Path, frames, size and render time.

    Raises
    ------
    PendubotError
        Bad ``fps``, ``speed``, window or suffix, or a result without samples; nothing is
        written then.
    """
    check_path(path)
    require_positive("dpi", dpi)
    anim = build_animation(results, fps=fps, speed=speed, trail=trail, start=start, stop=stop,
                           panel_width=panel_width)
    return anim.save(path, dpi=dpi)
