"""Compiling ahead in a second process (pendubot.simulation.ahead) and the cache probe it uses."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from functools import partial

from pendubot.simulation.ahead import CompileAhead


def _pid_to(path):
    with open(path, "w") as f:
        f.write(str(os.getpid()))


def _write_pid(path):
    return partial(_pid_to, str(path))


def _boom():
    raise RuntimeError("no")


def test_the_tasks_run_in_order_in_another_process_and_wait_returns_when_they_are_done(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    with CompileAhead([("a", _write_pid(a)), ("b", _write_pid(b))]) as ahead:
        ahead.wait("a")
        assert a.exists()
        ahead.wait()
        assert ahead.pending == []
    pid_a, pid_b = int(a.read_text()), int(b.read_text())
    assert pid_a == pid_b != os.getpid()
    assert a.stat().st_mtime_ns <= b.stat().st_mtime_ns


def test_a_failing_task_ends_and_the_next_still_runs(tmp_path):
    b = tmp_path / "b"
    with CompileAhead([("a", _boom), ("b", _write_pid(b))]) as ahead:
        ahead.wait("a")
        ahead.wait("b")
    assert b.exists()


def test_close_stops_a_child_still_at_work_and_leaves_nothing_pending():
    ahead = CompileAhead([("slow", partial(time.sleep, 60))])
    t0 = time.perf_counter()
    ahead.close()
    assert time.perf_counter() - t0 < 10
    assert ahead.pending == []
    ahead.wait()  # returns at once: the task is left to the parent


def test_a_child_that_dies_releases_the_waits():
    with CompileAhead([("die", partial(os._exit, 3)), ("never", partial(time.sleep, 0))]) as ahead:
        ahead.wait("never")
        assert ahead.pending == []


_LAW = textwrap.dedent('''
    from numba import njit

    @njit
    def law(theta, t, x, trig, w, z, h):
        return -2.0 * x[1]
''')


def test_in_cache_is_false_before_a_laws_first_compile_and_true_in_a_later_process(tmp_path):
    (tmp_path / "mylaw_ahead.py").write_text(_LAW)
    script = textwrap.dedent('''
        import sys
        sys.path.insert(0, sys.argv[1])
        import pendubot as pb
        from pendubot.simulation.loops import in_cache
        from mylaw_ahead import law
        before = in_cache(law)
        pb.simulate(pb.Pendubot(), law, duration=0.001)
        print(before, in_cache(law))
    ''')
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("XDG_CACHE_HOME", None)
    first = subprocess.run([sys.executable, "-c", script, str(tmp_path)], env=env,
                           capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["False", "True"]
    second = subprocess.run([sys.executable, "-c", script, str(tmp_path)], env=env,
                            capture_output=True, text=True, timeout=600)
    assert second.stdout.split() == ["True", "True"]


def test_reproduce_compiles_ahead_only_with_a_cold_cache(monkeypatch):
    from pendubot.report import beyond

    started = []
    monkeypatch.setattr(beyond, "CompileAhead", lambda tasks: started.append(
        [label for label, _ in tasks]) or "ahead")
    monkeypatch.setattr("pendubot.simulation.loops.in_cache", lambda law, *a: True)
    assert beyond.compile_ahead() is None
    monkeypatch.setattr("pendubot.simulation.loops.in_cache", lambda law, *a: False)
    assert beyond.compile_ahead() == "ahead"
    assert started == [["smr", "hanging"]]
