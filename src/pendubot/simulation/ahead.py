"""Compile ahead: loops that a long command needs later, compiled in a second process now.

Numba compiles on one core.  A command that knows which laws it will run (``reproduce``) can
have a second process compile some of them into the shared cache while it works on the
others; when it reaches them, :meth:`CompileAhead.wait` returns once they are there, and its
own first call loads them from the cache.  Worth it only with a cold cache: with a warm one
the second process would take a core from the command's own parallel runs.  Why and what it
saves: ``docs/design/infrastructure.md``.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence

__all__ = ["CompileAhead"]


def _child(tasks: Sequence[tuple[str, Callable[[], object]]], conn) -> None:
    """Run the tasks in order and report each: ``("done" | "failed", label)``."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the parent's close() ends it
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # the parent owns the terminal (its progress)
    os.dup2(devnull, 2)
    for label, task in tasks:
        try:
            task()
            conn.send(("done", label))
        except Exception:  # noqa: BLE001 - the parent compiles it itself
            conn.send(("failed", label))
    conn.close()


class CompileAhead:
    """Tasks ``(label, callable)`` run in order in a second process (each compiles something
    into the cache, say by a run of a few steps), and the parent's waits for them.

    The process is spawned, not forked: a fork of a process whose OpenMP threads have run
    (numba's parallel loops) can hang in the child's first parallel loop.  A task that fails,
    or a child that dies, costs nothing but the time: the parent then compiles on first use,
    as without this.

    Parameters
    ----------
    tasks : sequence of (str, callable)
        Labels (unique) and zero-argument callables (picklable: module-level functions or
        ``functools.partial`` of them), run in this order.
    """

    def __init__(self, tasks: Sequence[tuple[str, Callable[[], object]]]) -> None:
        self._labels = [label for label, _ in tasks]
        self._ended: set[str] = set()
        self._proc = None
        self._conn = None
        if not tasks:
            return
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(list(tasks), child), daemon=True)
        self._proc.start()
        child.close()
        self._conn = parent

    @property
    def pending(self) -> list[str]:
        """Labels not yet done (nor failed)."""
        self._drain(block=False)
        return [label for label in self._labels if label not in self._ended]

    def _drain(self, block: bool) -> None:
        while self._conn is not None and (block or self._conn.poll()):
            try:
                _, label = self._conn.recv()
            except (EOFError, OSError):  # the child has ended
                self._ended.update(self._labels)
                self._conn.close()
                self._conn = None
                return
            self._ended.add(label)
            return

    def wait(self, *labels: str) -> None:
        """Return once the tasks ``labels`` (all of them when none is given) have ended."""
        want = set(labels) if labels else set(self._labels)
        while not want <= self._ended:
            self._drain(block=True)
        if self._ended.issuperset(self._labels):
            self.close()

    def close(self) -> None:
        """Stop the child if it still runs (the tasks not ended are left to the parent)."""
        if self._proc is not None:
            if self._proc.is_alive():
                self._proc.terminate()
            self._proc.join()
            self._proc = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        self._ended.update(self._labels)

    def __enter__(self) -> CompileAhead:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
