"""Compiling ahead in a second process (pendubot.simulation.ahead) and the cache probe it uses."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

from pendubot.simulation.ahead import CompileAhead


def pid_to(path):
    """A task: write this process's id to ``path``."""
    with open(path, "w") as f:
        f.write(str(os.getpid()))


def boom():
    """A task that fails."""
    raise RuntimeError("no")


def die():
    """A task that ends its process."""
    os._exit(3)


#: The tasks above, as the second process finds them: this file's folder on its path
_HERE = os.path.dirname(os.path.abspath(__file__))


def _task(label, name, *args):
    return (label, f"test_ahead:{name}", args)


@pytest.fixture(autouse=True)
def _tests_importable(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [_HERE] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))


def test_the_tasks_run_in_order_in_another_process_and_wait_returns_when_they_are_done(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    with CompileAhead([_task("a", "pid_to", str(a)), _task("b", "pid_to", str(b))]) as ahead:
        ahead.wait("a")
        assert a.exists()
        ahead.wait()
        assert ahead.pending == []
    pid_a, pid_b = int(a.read_text()), int(b.read_text())
    assert pid_a == pid_b != os.getpid()
    assert a.stat().st_mtime_ns <= b.stat().st_mtime_ns


def test_a_failing_task_ends_and_the_next_still_runs(tmp_path):
    b = tmp_path / "b"
    with CompileAhead([_task("a", "boom"), _task("b", "pid_to", str(b))]) as ahead:
        ahead.wait("a")
        ahead.wait("b")
    assert b.exists()


def test_close_stops_a_child_still_at_work_and_leaves_nothing_pending():
    ahead = CompileAhead([("slow", "time:sleep", (60,))])
    t0 = time.perf_counter()
    ahead.close()
    assert time.perf_counter() - t0 < 10
    assert ahead.pending == []
    ahead.wait()  # returns at once: the task is left to the parent


def test_a_child_that_dies_releases_the_waits():
    with CompileAhead([_task("die", "die"), ("never", "time:sleep", (0,))]) as ahead:
        ahead.wait("never")
        assert ahead.pending == []


def test_the_second_process_does_not_run_the_parents_main_script(tmp_path):
    """A script that starts tasks at its top level (no ``if __name__ == "__main__"``) runs
    once: the second process imports only the tasks' modules."""
    log = tmp_path / "log"
    script = tmp_path / "script.py"
    script.write_text(textwrap.dedent(f'''
        import sys
        sys.path.insert(0, {_HERE!r})
        from pendubot.simulation.ahead import CompileAhead
        with open({str(log)!r}, "a") as f:
            f.write("ran\\n")
        with CompileAhead([("a", "test_ahead:pid_to", ({str(tmp_path / "pid")!r},))]) as a:
            a.wait()
    '''))
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert log.read_text() == "ran\n"
    assert (tmp_path / "pid").exists()


_LAW = textwrap.dedent('''
    from numba import njit

    @njit
    def law(theta, t, x, trig, w, z, h):
        return -2.0 * x[1]
''')


_COLD_SCRIPT = textwrap.dedent('''
    import sys
    sys.path.insert(0, sys.argv[1])
    import pendubot as pb
    from pendubot.simulation.kernel import shared_kernels
    from pendubot.simulation.loops import in_cache
    from mylaw_ahead import law
    before = in_cache(law)
    pb.simulate(pb.Pendubot(), law, duration=0.001)
    print(before, in_cache(law))
    for fn, sig in shared_kernels():
        print(fn.py_func.__name__, fn.signatures == [sig])
''')


@pytest.fixture(scope="module")
def cold_then_warm(tmp_path_factory):
    """A user law's first run in a process with an empty cache, then in a second process on
    that cache: each one's output of ``_COLD_SCRIPT`` (one compile serves the tests below)."""
    tmp = tmp_path_factory.mktemp("cold")
    (tmp / "mylaw_ahead.py").write_text(_LAW)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "cache"))
    env.pop("XDG_CACHE_HOME", None)
    runs = [subprocess.run([sys.executable, "-c", _COLD_SCRIPT, str(tmp)], env=env,
                           capture_output=True, text=True, timeout=600) for _ in range(2)]
    for run in runs:
        assert run.returncode == 0, run.stderr
    return [run.stdout.splitlines() for run in runs]


def test_in_cache_is_false_before_a_laws_first_compile_and_true_in_a_later_process(
        cold_then_warm):
    first, second = cold_then_warm
    assert first[0].split() == ["False", "True"]
    assert second[0].split() == ["True", "True"]


def test_the_shared_kernels_are_listed_with_the_signatures_a_loop_compiles_them_with(
        cold_then_warm):
    # in the empty cache, the user law's loop compiled every shared kernel (a loop reaches
    # them whatever its law), each with exactly the signature of shared_kernels(): what
    # compile_shared_kernels() compiles in the second process is what the command's loop loads
    from pendubot.simulation.kernel import shared_kernels

    rows = [line.split() for line in cold_then_warm[0][1:]]
    assert len(rows) == len(shared_kernels()) > 0
    assert [name for name, ok in rows if ok != "True"] == []


def test_reproduce_compiles_ahead_only_with_a_cold_cache(monkeypatch):
    from pendubot.report import beyond

    started = []
    monkeypatch.setattr(beyond, "CompileAhead", lambda tasks: started.append(
        [label for label, _, _ in tasks]) or "ahead")
    monkeypatch.setattr("pendubot.simulation.loops.in_cache", lambda law, *a: True)
    assert beyond.compile_ahead() is None
    monkeypatch.setattr("pendubot.simulation.loops.in_cache", lambda law, *a: False)
    assert beyond.compile_ahead() == "ahead"
    assert started == [["shared", "smr", "hanging"]]


def test_the_tasks_of_reproduce_name_functions_the_second_process_can_import(monkeypatch):
    import importlib

    from pendubot.report import beyond

    seen = []
    monkeypatch.setattr(beyond, "CompileAhead", seen.extend)
    monkeypatch.setattr("pendubot.simulation.loops.in_cache", lambda law, *a: False)
    beyond.compile_ahead()
    assert seen
    for _, target, args in seen:
        module, name = target.split(":")
        assert callable(getattr(importlib.import_module(module), name))
