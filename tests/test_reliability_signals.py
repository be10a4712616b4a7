"""SIGINT and SIGTERM: exit 130 / 143 with one line saying what was kept, no staging left.

The command runs in-process in the main thread (where Python delivers signals); a timer
thread sends the signal to this process while it runs.  (Stopping a long compiled loop
within 1 s is the simulator's part, not tested here.)
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from pendubot.cli.main import EXIT_INTERRUPTED, EXIT_TERMINATED, main

#: About 1-3 s: long enough for the signal to arrive in the middle.
LONG = ["simulate", "--controller", "smc", "--duration", "400", "--dt", "1e-5",
        "--record-every", "100000"]


def send_later(sig: int, delay: float) -> threading.Timer:
    t = threading.Timer(delay, os.kill, (os.getpid(), sig))
    t.start()
    return t


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, EXIT_TERMINATED, "SIGTERM"),
                                             (signal.SIGINT, EXIT_INTERRUPTED, "SIGINT")])
def test_a_signal_during_a_run_exits_with_its_code_and_one_line(tmp_path, capsys, sig, code,
                                                                  word):
    main(["simulate", "--controller", "smc", "--duration", "0.01", "--dt", "1e-3",
          "--out", str(tmp_path / "warm")])  # compiled code loaded before timing
    capsys.readouterr()
    out = tmp_path / "deep" / "run"
    timer = send_later(sig, 0.2)
    try:
        status = main([*LONG, "--out", str(out)])
    finally:
        timer.cancel()
    _, err = capsys.readouterr()
    assert status == code
    assert err.count("\n") == 1 and word in err and "nothing was written" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["warm"]  # no staging, no folder


def test_sigterm_keeps_the_previous_results_whole(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--controller", "smc", "--duration", "0.01", "--dt", "1e-3",
                 "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    timer = send_later(signal.SIGTERM, 0.2)
    try:
        status = main([*LONG, "--out", str(out)])
    finally:
        timer.cancel()
    assert status == EXIT_TERMINATED
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_the_sigterm_handler_is_removed_after_main(tmp_path, capsys):
    before = signal.getsignal(signal.SIGTERM)
    main(["simulate", "--controller", "smc", "--duration", "0.01", "--dt", "1e-3",
          "--out", str(tmp_path / "o")])
    assert signal.getsignal(signal.SIGTERM) is before


def test_an_installed_command_terminated_by_sigterm_exits_143(tmp_path):
    """End to end: the real process, SIGTERM once it has started the run."""
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    proc = subprocess.Popen([sys.executable, "-c",
                             "import sys; from pendubot.cli.main import main; "
                             "print('ready', flush=True); sys.exit(main(sys.argv[1:]))",
                             *LONG, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == EXIT_TERMINATED, err
    assert err.strip().count("\n") == 0 and "SIGTERM" in err
    assert list(tmp_path.iterdir()) == []
