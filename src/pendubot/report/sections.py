"""What every part of the ``reproduce`` report shares: a section, the paper's figure names,
number formatting.

The paper's sections (:mod:`pendubot.report.reproduce`) and the sections beyond it
(:mod:`pendubot.report.beyond` and the modules it gathers) import these from here, never from
each other, so that no two report modules import each other in a circle.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import PendubotError

if TYPE_CHECKING:  # pragma: no cover - matplotlib is imported when a figure is checked
    from matplotlib.figure import Figure

__all__ = ["ReportSection", "FIGURE_FILES", "format_metric"]

#: Figure files of section IV written by :func:`pendubot.report.reproduce`, with their
#: captions (no other section may use these names).
FIGURE_FILES = {
    "fig2.png": "Fig. 2: membership functions of the TS regulator over q1",
    "fig5.png": "Fig. 5: tracking of y_ref by q2, (a) TS, (b) SM",
    "fig6.png": "Fig. 6: tracking error q2 - y_ref, (a) TS, (b) SM",
    "fig7.png": "Fig. 7: control signal u(t), (a) TS, (b) SM",
    "fig8.png": "Fig. 8: q2 tracking with the torque pulses, (a) TS, (b) SM",
    "fig_q1.png": "q1 and the absolute angle q1 + q2 of link 2 (not in the paper)",
}


@dataclass(frozen=True)
class ReportSection:
    """A Markdown section appended to the report.

    Attributes
    ----------
    title : str
        Heading (rendered as ``## title``).
    body : str
        Markdown text; refer to figures by their file names (relative links).
    figures : tuple of (str, Figure)
        Figures written beside ``report.md`` under the given ``.png`` file names.
    files : tuple of (str, bytes)
        Other files written beside ``report.md`` as they are (e.g. animated GIFs), under
        plain file names that are not ``.png``.
    """

    title: str
    body: str
    figures: tuple[tuple[str, Figure], ...] = ()
    files: tuple[tuple[str, bytes], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.title, str) or not self.title.strip():
            raise PendubotError("a report section needs a non-empty title")
        if not isinstance(self.body, str):
            raise PendubotError("a report section's body must be a string")
        if self.figures:
            from matplotlib.figure import Figure
        for name, fig in self.figures:
            if (not isinstance(name, str) or not name.endswith(".png") or os.sep in name
                    or name.startswith(".") or name in FIGURE_FILES):
                raise PendubotError(f"report figure name {name!r} must be a new plain "
                                    "'<name>.png' file name")
            if not isinstance(fig, Figure):
                raise PendubotError(f"report figure {name!r} is not a matplotlib Figure")
        for name, data in self.files:
            if (not isinstance(name, str) or os.sep in name or name.startswith(".")
                    or "." not in name or name.endswith((".png", ".md", ".json"))):
                raise PendubotError(f"report file name {name!r} must be a plain file name "
                                    "with a suffix other than .png, .md and .json")
            if not isinstance(data, bytes):
                raise PendubotError(f"report file {name!r} must be given as bytes")


# -- numbers ----------------------------------------------------------------------------------
def format_metric(v, digits: int = 4) -> str:
    """A metric for a table: ``digits`` significant digits, ``-`` for None, ``n/a`` for NaN."""
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    v = float(v)
    if math.isnan(v):
        return "n/a"
    return f"{v:.{digits}g}"
