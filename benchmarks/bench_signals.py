"""Seconds from SIGINT / SIGTERM to the exit of a long command (target: within 1 s).

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_signals.py``).  Each command
is started as a real process, given 15 s to import, design and enter its compiled loop (a
short run of the same command has filled the compile cache), then sent the signal; the
table gives the time from the signal to the process's exit, the exit status and its one line.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
TARGET_S = 1.0

#: Commands that run far longer than the delay before the signal (minutes when not stopped).
COMMANDS = {
    "simulate ts, 3e8 steps": ["simulate", "--controller", "ts", "--duration", "3000",
                               "--dt", "1e-5", "--record-every", "1000000"],
    "simulate smr, 3e8 steps": ["simulate", "--controller", "smr", "--duration", "3000",
                                "--dt", "1e-5", "--record-every", "1000000"],
    "montecarlo ts, 2000 x 200 s": ["montecarlo", "--controller", "ts", "--runs", "2000",
                                    "--duration", "200", "--no-progress"],
    "montecarlo ts, 20000 x 20 s (packs)": ["montecarlo", "--controller", "ts", "--runs",
                                            "20000", "--duration", "20", "--no-progress"],
}


def run(argv: list[str], out: Path, sig: int | None, delay: float) -> tuple[float, int, str]:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen([sys.executable, "-m", "pendubot", *argv, "--out", str(out),
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=env)
    if sig is None:  # warm-up: compile (or load) what the command runs
        proc.communicate()
        return 0.0, proc.returncode, ""
    time.sleep(delay)
    t0 = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate()
    lines = err.strip().splitlines()
    return time.monotonic() - t0, proc.returncode, lines[-1] if lines else ""


def main() -> None:
    print(f"{'command':<40} {'signal':<8} {'to exit [s]':>11} {'status':>6}  line")
    with tempfile.TemporaryDirectory() as tmp:
        for name, argv in COMMANDS.items():
            run([*argv, "--duration", "0.1", "--force"], Path(tmp) / "warm", None, 0.0)
            for sig in (signal.SIGINT, signal.SIGTERM):
                dt, status, line = run([*argv, "--force"], Path(tmp) / "out", sig, 15.0)
                flag = "" if dt <= TARGET_S else f"  (over the {TARGET_S:g} s target)"
                print(f"{name:<40} {sig.name:<8} {dt:>11.3f} {status:>6}  {line}{flag}")


if __name__ == "__main__":
    main()
