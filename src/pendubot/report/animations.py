"""A report section with a short animated GIF of each controller's run."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Mapping

from ..animation import animate
from ..simulation.result import Result
from .sections import ReportSection

__all__ = ["animation_section", "GIF_SECONDS", "GIF_FPS", "GIF_DPI"]

#: What each GIF shows: the first GIF_SECONDS of the run at GIF_FPS, real time.
GIF_SECONDS = 5.0
GIF_FPS = 15.0
#: Pixels per inch of the 7 x 3.5 in panel (420 x 210 pixels).
GIF_DPI = 60.0


def animation_section(results: Mapping[str, Result], *, seconds: float = GIF_SECONDS,
                      fps: float = GIF_FPS, dpi: float = GIF_DPI) -> ReportSection:
    """One ``anim_<name>.gif`` per run (the first ``seconds`` of it, real time), with sizes.

    Parameters
    ----------
    results : mapping of str to Result
        A run per controller name (e.g. the comparison's nominal runs).
    seconds, fps, dpi : float
        Length [s], frame rate [1/s] and resolution [pixels per inch] of each GIF.

    Returns
    -------
    ReportSection
        The GIFs as the section's ``files``.
    """
    files, lines = [], []
    with tempfile.TemporaryDirectory(prefix="pendubot-anim-") as tmp:
        for name, res in results.items():
            fname = f"anim_{name}.gif"
            info = animate(res, Path(tmp) / fname, fps=fps, stop=seconds, dpi=dpi)
            files.append((fname, info.path.read_bytes()))
            end = (f", stops at the divergence at t = {res.diverged_at:.3g} s"
                   if res.diverged_at is not None and res.diverged_at <= seconds else "")
            lines += [f"**`{name}`** ({info.frames} frames, {info.size_bytes / 1024:.0f} KiB"
                      f"{end}):", "", f"![{name}: the first {seconds:g} s]({fname})", ""]
    body = "\n".join([
        f"The first {seconds:g} s of each controller's nominal run, in real time at "
        f"{fps:g} frames per second: link 1 (dark) and link 2 to scale, link 2's reference "
        "pose (q2 = y_ref) as a dashed ghost, the trail of the tip over the last second, the "
        "applied torque as a bar, and q2 with y_ref and the torque as they unfold. Make any "
        "run's animation with `pendubot simulate ... --out RUN` then "
        "`pendubot animate RUN --out RUN.gif` (or `.mp4`); `pendubot compare --animate` "
        "draws all controllers side by side.",
        "",
        *lines,
    ])
    return ReportSection("See it move", body.rstrip(), files=tuple(files))
