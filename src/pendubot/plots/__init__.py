"""Layer 6: figures of section IV from :class:`~pendubot.Result` objects (matplotlib, Agg)."""

from .figures import (
    COLORS,
    delta_q2,
    envelope,
    fig2_memberships,
    fig5_tracking,
    fig6_error,
    fig7_control,
    fig8_disturbance,
    fig_q1,
    save_figure,
)

__all__ = [
    "COLORS",
    "delta_q2",
    "envelope",
    "fig2_memberships",
    "fig5_tracking",
    "fig6_error",
    "fig7_control",
    "fig8_disturbance",
    "fig_q1",
    "save_figure",
]
