"""The outcome of one simulation: trajectory arrays, status and metrics.

Metric definitions (computed in the compiled loop over every step, whatever ``record_every``;
``e_k = q2(t_k) - y_ref(t_k)``, sums over the ``n`` steps ``k = 0 .. n-1`` that were taken)::

    mean_abs_error   (1/n) sum |e_k|                      [rad]  the paper's "average tracking error"
    rms_error        sqrt((1/n) sum e_k^2)                [rad]
    max_abs_error    max |e_k|                            [rad]
    max_abs_tau      max |tau_k|                          [N m]
    control_energy   sum tau_k^2 dt  (= integral of tau^2, tau held per step)   [N^2 m^2 s]
    chattering       sum_{k>=1} |u_k - u_{k-1}| / (n dt)  (total variation of u per second) [N m/s]
    q1_min, q1_max   extrema of q1 over the states reached [rad]
    mean_abs_error_second_half   as mean_abs_error over k >= n_total // 2  [rad]
    status           "ok" or "diverged";  diverged_at  time of the first diverged state [s] or None
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PendubotError
from . import kernel as _k

__all__ = ["Result", "metrics_from_accumulators", "METRIC_NAMES", "TRAJECTORY_FILE",
           "TRAJECTORY_COLUMNS", "METRICS_FILE"]

#: Files of a run directory (``pendubot simulate --out DIR``; read back by :meth:`Result.read`).
from ..formats import METRICS_FILE, TRAJECTORY_COLUMNS, TRAJECTORY_FILE  # noqa: E402

METRIC_NAMES = (
    "mean_abs_error", "rms_error", "max_abs_error", "max_abs_tau", "control_energy",
    "chattering", "q1_min", "q1_max", "mean_abs_error_second_half", "status", "diverged_at",
)


def metrics_from_accumulators(acc: np.ndarray, dt: float, status: int, k_div: int) -> dict:
    """The metrics of the module docstring from the loop's accumulator array ``acc``."""
    n = acc[_k.ACC_STEPS]
    n2 = acc[_k.ACC_STEPS_2ND]
    nan = float("nan")
    return {
        "mean_abs_error": float(acc[_k.ACC_SUM_ABS_E] / n) if n else nan,
        "rms_error": float(math.sqrt(acc[_k.ACC_SUM_E2] / n)) if n else nan,
        "max_abs_error": float(acc[_k.ACC_MAX_ABS_E]),
        "max_abs_tau": float(acc[_k.ACC_MAX_ABS_TAU]),
        "control_energy": float(acc[_k.ACC_SUM_TAU2]),
        "chattering": float(acc[_k.ACC_TV_U] / (n * dt)) if n else nan,
        "q1_min": float(acc[_k.ACC_Q1_MIN]),
        "q1_max": float(acc[_k.ACC_Q1_MAX]),
        "mean_abs_error_second_half": float(acc[_k.ACC_SUM_ABS_E_2ND] / n2) if n2 else nan,
        "status": "ok" if status == _k.STATUS_OK else "diverged",
        "diverged_at": None if k_div < 0 else float(k_div * dt),
    }


@dataclass(frozen=True, eq=False)
class Result:
    """One closed-loop run.  Row ``k`` holds the state at ``t[k]`` and the torques held over
    ``[t[k], t[k] + record_every dt)``'s first step.

    Attributes
    ----------
    t : ndarray, (nrec,)
        Sample times [s].
    x : ndarray, (nrec, 4)
        States ``[q1, q2, dq1, dq2]`` [rad, rad, rad/s, rad/s].
    u : ndarray, (nrec,)
        Controller output [N m].
    tau : ndarray, (nrec,)
        Torque applied to the plant over the step (the controller output after delay,
        saturation, actuator lag and torque noise, plus the disturbance) [N m].
    y_ref : ndarray, (nrec,)
        Reference for ``q2`` [rad].
    status : str
        ``"ok"`` or ``"diverged"``.
    diverged_at : float or None
        Time of the first diverged state [s].
    dt : float
        Integration step [s].
    config : dict
        Everything the run was configured with (JSON-friendly), the imperfections under
        ``"imperfections"``.
    x_meas : ndarray, (nrec, 4), or None
        The measured state the controller last used at ``t[k]`` (after noise, quantization
        and velocity estimation; equal to ``x`` at controller samples of an ideal loop).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    y_ref: np.ndarray
    status: str
    diverged_at: float | None
    dt: float
    config: dict = field(default_factory=dict)
    _metrics: dict = field(default_factory=dict, repr=False)
    x_meas: np.ndarray | None = None

    @property
    def q1(self) -> np.ndarray:
        """Shoulder angle [rad], shape (nrec,)."""
        return self.x[:, 0]

    @property
    def q2(self) -> np.ndarray:
        """Elbow angle [rad], shape (nrec,)."""
        return self.x[:, 1]

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``q2 - y_ref`` [rad], shape (nrec,)."""
        return self.x[:, 1] - self.y_ref

    @property
    def absolute_angle2(self) -> np.ndarray:
        """Absolute angle of link 2 from the horizontal, ``q1 + q2`` [rad]."""
        return self.x[:, 0] + self.x[:, 1]

    @property
    def ok(self) -> bool:
        """True if the run reached its end without diverging."""
        return self.status == "ok"

    def metrics(self) -> dict[str, Any]:
        """The metrics of the module docstring, as a new dict."""
        return dict(self._metrics)

    def table(self) -> np.ndarray:
        """Trajectory as one array, shape (nrec, 8), columns ``t q1 q2 dq1 dq2 u tau y_ref``."""
        return np.column_stack([self.t, self.x, self.u, self.tau, self.y_ref])

    @classmethod
    def read(cls, run_dir: str | os.PathLike) -> "Result":
        """Read a run directory written by ``pendubot simulate --out DIR`` back into a Result.

        ``DIR/trajectory.csv`` holds :meth:`table` under the header ``TRAJECTORY_COLUMNS``;
        ``DIR/metrics.json`` the metrics (key ``"metrics"``; a NaN, stored as null, comes
        back as NaN) and the configuration (key ``"config"``).  ``x_meas`` is not stored and
        comes back as None.

        Parameters
        ----------
        run_dir : path-like
            The directory.

        Returns
        -------
        Result

        Raises
        ------
        PendubotError
            A missing directory or file, or a file that is not what ``simulate`` writes
            (wrong header, non-numeric or ragged rows, times that are not finite and
            increasing, a metrics file without status or configuration).
        """
        d = Path(run_dir)
        if not d.is_dir():
            raise PendubotError(f"run directory {d} not found (expected the --out of "
                                "'pendubot simulate')" if not d.exists()
                                else f"run path {d} is not a directory")
        traj, meta = d / TRAJECTORY_FILE, d / METRICS_FILE
        for f in (traj, meta):
            if not f.is_file():
                raise PendubotError(f"{f} not found: {d} is not a 'pendubot simulate' output")
        try:
            doc = json.loads(meta.read_text(encoding="utf-8"))
            metrics, config = dict(doc["metrics"]), dict(doc["config"])
            # write_json stores NaN as null: give the float metrics their NaN back
            metrics = {k: (math.nan if v is None and k not in ("status", "diverged_at") else v)
                       for k, v in metrics.items()}
            status, dt = str(metrics["status"]), float(config["dt"])
            div = metrics.get("diverged_at")
            diverged_at = None if div is None else float(div)
        except OSError as exc:
            raise PendubotError(f"cannot read {meta}: {exc.strerror}") from None
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise PendubotError(f"{meta} is not a metrics file of 'pendubot simulate' "
                                f"({type(exc).__name__}: {exc})") from None
        if status not in ("ok", "diverged") or (status == "diverged") != (diverged_at is not None):
            raise PendubotError(f"{meta}: inconsistent status {status!r} and diverged_at "
                                f"{diverged_at!r}")
        try:
            with traj.open(encoding="utf-8") as fh:
                header = fh.readline().strip()
                if tuple(h.strip() for h in header.split(",")) != TRAJECTORY_COLUMNS:
                    raise PendubotError(f"{traj}: header {header[:80]!r} is not "
                                        f"{','.join(TRAJECTORY_COLUMNS)}")
                rows = np.loadtxt(fh, delimiter=",", dtype=np.float64, ndmin=2)
        except PendubotError:
            raise
        except OSError as exc:
            raise PendubotError(f"cannot read {traj}: {exc.strerror}") from None
        except (ValueError, UnicodeDecodeError) as exc:
            raise PendubotError(f"{traj} is not a trajectory table: "
                                f"{' '.join(str(exc).split())}") from None
        if rows.shape[0] < 1 or rows.shape[1] != len(TRAJECTORY_COLUMNS):
            raise PendubotError(f"{traj}: expected rows of {len(TRAJECTORY_COLUMNS)} numbers, "
                                f"got an array of shape {rows.shape}")
        t = rows[:, 0]
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            raise PendubotError(f"{traj}: the times t are not finite and increasing")
        return cls(t=t.copy(), x=rows[:, 1:5].copy(), u=rows[:, 5].copy(),
                   tau=rows[:, 6].copy(), y_ref=rows[:, 7].copy(), status=status,
                   diverged_at=diverged_at, dt=dt, config=config, _metrics=metrics)
