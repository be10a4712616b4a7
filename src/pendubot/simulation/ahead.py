"""Compile ahead: loops that a long command needs later, compiled in a second process now.

Numba compiles on one core.  A command that knows which laws it will run (``reproduce``) can
have a second process compile some of them into the shared cache while it works on the
others; when it reaches them, :meth:`CompileAhead.wait` returns once they are there, and its
own first call loads them from the cache.  Worth it only with a cold cache: with a warm one
the second process would take a core from the command's own parallel runs.  Why and what it
saves: ``docs/design/infrastructure.md``.
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

__all__ = ["CompileAhead"]

#: A task: its label, the function to call as ``"package.module:name"``, and its arguments
#: (JSON values).
Task = tuple[str, str, Sequence]


def _child() -> None:
    """The second process: run the tasks read from stdin (one JSON line each) in order, and
    report each on stdout as ``done LABEL`` or ``failed LABEL``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    out = sys.stdout
    sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - the tasks print nothing of use
    for line in sys.stdin:
        label, target, args = json.loads(line)
        try:
            module, name = target.split(":")
            getattr(importlib.import_module(module), name)(*args)
            out.write(f"done {label}\n")
        except Exception:  # noqa: BLE001 - the parent compiles it itself
            out.write(f"failed {label}\n")
        out.flush()


class CompileAhead:
    """Tasks run in order in a second Python process (each compiles something into the cache,
    say by a run of a few steps), and the parent's waits for them.

    The process is a fresh interpreter (``python -c``) that imports only the tasks' modules:
    not a fork (a fork of a process whose OpenMP threads have run can hang in the child's
    first parallel loop), and not ``multiprocessing``'s spawn, which imports the parent's
    main script again.  A task that fails, or a child that dies or cannot start, costs
    nothing but the time: the parent then compiles on first use, as without this.

    Parameters
    ----------
    tasks : sequence of (str, str, sequence)
        ``(label, "package.module:function", args)``: unique labels, module-level functions
        and their JSON-serialisable arguments, run in this order.
    """

    def __init__(self, tasks: Sequence[Task]) -> None:
        self._labels = [label for label, _, _ in tasks]
        self._ended: set[str] = set()
        self._cond = threading.Condition()
        self._proc: subprocess.Popen | None = None
        if not tasks:
            return
        src = str(Path(__file__).resolve().parents[2])  # where this pendubot is imported from
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [src] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", "from pendubot.simulation.ahead import _child; _child()"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                env=env, text=True)
            assert self._proc.stdin is not None
            for label, target, args in tasks:
                self._proc.stdin.write(json.dumps([label, target, list(args)]) + "\n")
            self._proc.stdin.close()
        except (OSError, ValueError):  # no second process: the parent does it all
            self.close()
            return
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        """Mark the tasks the child reports, and all of them once it has ended."""
        assert self._proc is not None and self._proc.stdout is not None
        for line in self._proc.stdout:
            _, _, label = line.strip().partition(" ")
            with self._cond:
                self._ended.add(label)
                self._cond.notify_all()
        with self._cond:
            self._ended.update(self._labels)
            self._cond.notify_all()

    @property
    def pending(self) -> list[str]:
        """Labels not yet done (nor failed)."""
        with self._cond:
            return [label for label in self._labels if label not in self._ended]

    def wait(self, *labels: str) -> None:
        """Return once the tasks ``labels`` (all of them when none is given) have ended."""
        want = set(labels) if labels else set(self._labels)
        with self._cond:
            self._cond.wait_for(lambda: want <= self._ended)

    def close(self) -> None:
        """Stop the child if it still runs (the tasks not ended are left to the parent)."""
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.terminate()
            self._proc.wait()
        with self._cond:
            self._ended.update(self._labels)
            self._cond.notify_all()

    def __enter__(self) -> CompileAhead:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
