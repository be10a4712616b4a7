"""SIGINT and SIGTERM: exit 130 / 143 with one line saying what was kept, no staging left.

The command runs in-process in the main thread (where Python delivers signals); a timer
thread sends the signal to this process while it runs.  The run is long (3e8 compiled steps,
15 s or more), so a command that returns soon after the signal was stopped by it, in the
middle of the compiled loop.  (How soon, against the 1 s target: ``benchmarks/bench_signals.py``.)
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

import pendubot as pb
from pendubot.cli.main import EXIT_INTERRUPTED, EXIT_TERMINATED, main

#: 3e8 steps of the TS loop (it stays on the reference): 15 s and more, so the signal always
#: arrives in the middle of it.
LONG = ["simulate", "--controller", "ts", "--duration", "3000", "--dt", "1e-5",
        "--record-every", "1000000"]
WARM = ["simulate", "--controller", "ts", "--duration", "0.01", "--dt", "1e-3"]

#: A bound far below the run's length and far above the time between two checks of the flag.
STOPPED_SOON = 5.0


def send_later(sig: int, delay: float) -> threading.Timer:
    """Send ``sig`` to this process after ``delay`` s; the timer's ``sent`` is when it did."""
    def send() -> None:
        t.sent = time.monotonic()
        os.kill(os.getpid(), sig)

    t = threading.Timer(delay, send)
    t.sent = float("inf")
    t.start()
    return t


@pytest.fixture
def sigint_raises():
    """Python's own SIGINT handler while the test runs (a pytest-xdist worker ignores SIGINT,
    and a command keeps an ignored signal ignored, as a background job should)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.mark.usefixtures("sigint_raises")
@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, EXIT_TERMINATED, "SIGTERM"),
                                             (signal.SIGINT, EXIT_INTERRUPTED, "SIGINT")])
def test_a_signal_during_a_run_exits_with_its_code_and_one_line(tmp_path, capsys, sig, code,
                                                                  word):
    main([*WARM, "--out", str(tmp_path / "warm")])  # compiled code loaded before timing
    capsys.readouterr()
    out = tmp_path / "deep" / "run"
    timer = send_later(sig, 0.5)
    try:
        status = main([*LONG, "--out", str(out)])
        returned = time.monotonic()
    finally:
        timer.cancel()
    _, err = capsys.readouterr()
    assert status == code
    assert returned - timer.sent < STOPPED_SOON
    assert err.count("\n") == 1 and word in err and "nothing was written" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["warm"]  # no staging, no folder


def test_sigterm_keeps_the_previous_results_whole(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*WARM, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    timer = send_later(signal.SIGTERM, 0.5)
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


def test_a_signal_during_a_publication_is_raised_after_it():
    """The publication's renames are never cut: the signal waits for the block's end, even when
    another thread (the timer's, here) could receive it."""
    from pendubot.cli.main import Terminated, _sigterm_raises
    from pendubot.io import signals_deferred

    steps = []
    with pytest.raises(Terminated), _sigterm_raises():
        with signals_deferred():
            timer = send_later(signal.SIGTERM, 0.0)
            timer.join()
            for i in range(10**6):  # bytecodes in which a handler would run
                pass
            steps.append("renamed")
        steps.append("after")  # not reached: the held signal is raised as the block ends
    assert steps == ["renamed"]


@pytest.mark.usefixtures("sigint_raises")
@pytest.mark.parametrize("lockstep", [True, False])
def test_ctrl_c_stops_a_long_batch_soon(plant, ts, lockstep):
    """64 runs x 200 s (2.6e8 steps, far more than 5 s of work): Ctrl-C is seen between the
    pieces of the compiled batch, packs and run-by-run alike."""
    pb.simulate_batch(plant, ts, duration=0.01, runs=64, lockstep=lockstep)  # compiled first
    timer = send_later(signal.SIGINT, 0.5)
    try:
        with pytest.raises(KeyboardInterrupt):
            pb.simulate_batch(plant, ts, duration=200.0, runs=64, lockstep=lockstep)
        returned = time.monotonic()
    finally:
        timer.cancel()
    assert returned - timer.sent < STOPPED_SOON


@pytest.mark.parametrize("signum, exc", [(signal.SIGTERM, "Terminated"),
                                          (signal.SIGINT, "KeyboardInterrupt")])
def test_a_signal_raised_inside_a_c_callback_is_not_lost(signum, exc, capsys):
    """llvmlite calls Python back from C while numba compiles; an exception raised there is
    dropped by ctypes ("Exception ignored"), so the signal is sent again once it returns
    (CI saw a SIGTERM lost this way: the command ran on and exited 0)."""
    import ctypes

    from pendubot.cli import main as cli_main

    callback = ctypes.CFUNCTYPE(None)(lambda: signal.raise_signal(signum))
    expected = cli_main.Terminated if exc == "Terminated" else KeyboardInterrupt
    reached = []
    with pytest.raises(expected):
        with cli_main._sigterm_raises():
            callback()  # the handler raises inside the callback: dropped
            reached.append("after the callback")
            time.sleep(5.0)  # the signal sent again arrives here
            reached.append("not stopped")
    assert reached == ["after the callback"]
    assert "Exception ignored" not in capsys.readouterr().err
