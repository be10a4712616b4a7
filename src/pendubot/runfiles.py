"""The two files of one run, as ``pendubot simulate --out`` writes them, built in memory.

``trajectory.csv`` (columns :data:`TRAJECTORY_COLUMNS`, those of :meth:`pendubot.Result.table`:
row ``k`` is the state at ``t_k`` and the torques held over ``[t_k, t_{k+1})``, full double
precision) and ``metrics.json`` (:func:`run_record`: the metrics and the whole configuration).
The CLI writes them to a directory (all or nothing, :func:`pendubot.io.result_dir`); the
playground (:mod:`pendubot.serve`) returns them over HTTP without touching the disk.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from . import __version__
from .io import csv_text, json_text

__all__ = ["TRAJECTORY_FILE", "TRAJECTORY_COLUMNS", "METRICS_FILE", "design_settings",
           "run_record", "trajectory_csv", "metrics_json"]

from .formats import METRICS_FILE, TRAJECTORY_COLUMNS, TRAJECTORY_FILE  # noqa: E402


def design_settings(design: Any) -> dict[str, Any]:
    """The design's scalar and small-array fields (for metrics.json)."""
    out: dict[str, Any] = {}
    if not dataclasses.is_dataclass(design):
        return out
    for f in dataclasses.fields(design):
        if f.name.startswith("_") or f.name in ("params", "reference"):
            continue
        v = getattr(design, f.name)
        if isinstance(v, (bool, int, float, str)) or v is None:
            out[f.name] = v
        elif isinstance(v, np.ndarray) and v.size <= 64 and v.dtype.kind in "biuf":
            out[f.name] = v.tolist()
        elif isinstance(v, np.ndarray) and v.size <= 64 and v.dtype.kind == "c":
            # complex values (the exact design's Floquet multipliers) as [re, im] pairs
            out[f.name] = np.stack([v.real, v.imag], axis=-1).tolist()
    return out


def trajectory_csv(table: np.ndarray) -> str:
    """``trajectory.csv`` of a trajectory table, shape (nrec, 8) (:meth:`pendubot.Result.table`)."""
    table = np.asarray(table, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != len(TRAJECTORY_COLUMNS):  # pragma: no cover - a bug
        raise RuntimeError(f"a trajectory table has shape (n, {len(TRAJECTORY_COLUMNS)}) with "
                           f"columns {', '.join(TRAJECTORY_COLUMNS)}, got {table.shape}")
    return csv_text(TRAJECTORY_COLUMNS, table)


def run_record(*, command: str, argv: list[str], metrics: Mapping[str, Any], config: Any,
               controller: Mapping[str, Any], scenario: Any, params: Any,
               params_file: str | None, plant_params: Any, plant_params_file: str | None,
               reference: Any, rows: int, **extra: Any) -> dict[str, Any]:
    """The content of ``metrics.json`` (the keys ``pendubot simulate`` writes, then ``extra``).

    Parameters
    ----------
    command, argv
        How the run was started (a shell command line and its words).
    metrics : mapping
        :meth:`pendubot.Result.metrics` (``status`` and ``diverged_at`` are copied to the top).
    config
        :attr:`pendubot.Result.config`.
    controller : mapping
        ``{"name", "options", "settings"}`` (``settings``: :func:`design_settings`).
    scenario, params, plant_params, reference
        JSON-friendly descriptions of the scenario, the design and plant parameters, the
        reference.
    params_file, plant_params_file : str or None
        Files the parameters came from.
    rows : int
        Rows of ``trajectory.csv``.
    **extra
        Further top-level keys (e.g. the playground's change log).
    """
    return {
        "command": command,
        "argv": list(argv),
        "pendubot_version": __version__,
        "status": metrics["status"],
        "diverged_at": metrics["diverged_at"],
        "metrics": dict(metrics),
        "config": config,
        "controller": dict(controller),
        "scenario": scenario,
        "params": params,
        "params_file": params_file,
        "plant_params": plant_params,
        "plant_params_file": plant_params_file,
        "reference": reference,
        "trajectory": {"file": TRAJECTORY_FILE, "columns": list(TRAJECTORY_COLUMNS),
                       "rows": int(rows)},
        **extra,
    }


def metrics_json(record: Mapping[str, Any]) -> str:
    """``metrics.json`` text of a :func:`run_record` (NaN and inf written as null)."""
    return json_text(record)
