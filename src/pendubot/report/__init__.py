"""Layer 6: the Markdown report of section IV (:func:`reproduce`), from results only."""

from .reproduce import (
    EXTRA_SECTIONS_MARKER,
    FIGURE_FILES,
    PAPER_MEAN_ABS_ERROR,
    RUN_KEYS,
    ReportSection,
    Run,
    build_figures,
    render_report,
    reproduce,
    run_section_iv,
)

__all__ = [
    "reproduce",
    "run_section_iv",
    "build_figures",
    "render_report",
    "ReportSection",
    "Run",
    "RUN_KEYS",
    "FIGURE_FILES",
    "PAPER_MEAN_ABS_ERROR",
    "EXTRA_SECTIONS_MARKER",
]
