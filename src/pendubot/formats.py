"""Names and columns of the files a ``pendubot simulate`` result set holds (no imports)."""

__all__ = ["TRAJECTORY_FILE", "TRAJECTORY_COLUMNS", "METRICS_FILE"]

TRAJECTORY_FILE = "trajectory.csv"
#: Columns of trajectory.csv: those of :meth:`pendubot.Result.table` (row ``k``: the state at
#: ``t_k`` and the torques held over ``[t_k, t_{k+1})``).
TRAJECTORY_COLUMNS = ("t", "q1", "q2", "dq1", "dq2", "u", "tau", "y_ref")
METRICS_FILE = "metrics.json"
