"""Progress of long operations, reported on a stream: steps, bars with an estimate, compiles.

Functions that take long accept ``progress=``: a :class:`Progress`, or None (the API's default)
for silence.  The command line passes ``Progress(sys.stderr)`` unless ``--quiet``.  Importing
this module imports neither numba nor tqdm; they are imported when a report needs them.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import Any, Iterator, TextIO

from .errors import PendubotError

__all__ = ["Progress", "as_progress"]


@dataclass(frozen=True)
class Progress:
    """Where progress goes: a text stream (stderr in the CLI), or nowhere.

    Attributes
    ----------
    stream : text stream or None
        Destination of the lines and bars; None reports nothing (:meth:`silent`).
    """

    stream: TextIO | None = None

    @classmethod
    def silent(cls) -> "Progress":
        """A progress that reports nothing."""
        return cls(None)

    @property
    def enabled(self) -> bool:
        """True if anything is reported."""
        return self.stream is not None

    def note(self, text: str) -> None:
        """Write one line (above any bar in progress)."""
        if self.stream is None:
            return
        from tqdm import tqdm

        tqdm.write(text, file=self.stream)
        self.stream.flush()

    def bar(self, total: float, desc: str, unit: str = "run", **options: Any):
        """A tqdm bar of ``total`` ``unit`` with an estimate of the time left (a no-op bar when
        silent); use it as a context manager and call ``update(n)``.  A block left by an
        exception clears its bar, so that the error's one line is all that stays."""
        from tqdm import tqdm

        class _Bar(tqdm):
            def __exit__(self, exc_type, exc_value, traceback):
                if exc_type is not None:
                    self.leave = False
                return super().__exit__(exc_type, exc_value, traceback)

        return _Bar(total=total, desc=desc, unit=unit, file=self.stream, dynamic_ncols=True,
                    disable=self.stream is None, **options)

    @contextlib.contextmanager
    def compiles(self) -> Iterator[None]:
        """Report every numba compilation that happens inside the block.

        A dispatcher that must compile (its signature is neither in memory nor in the cache,
        as on the first run after an install or an edit of the compiled sources) gets a line
        ``compiling NAME ...`` when its compilation starts and ``compiled NAME in T s`` when
        it ends; functions it compiles in turn are part of its time.  Loading from the cache
        reports nothing.  Uses numba's event API (``numba.core.event``, kind
        ``"numba:compile"``), with a listener registered for the block only.
        """
        if self.stream is None:
            yield
            return
        from numba.core import event

        report = self

        class _Listener(event.Listener):
            depth = 0
            started = 0.0

            def on_start(self, ev: event.Event) -> None:
                self.depth += 1
                if self.depth == 1:
                    self.started = time.perf_counter()
                    report.note(f"compiling {_describe(ev.data['dispatcher'])}...")

            def on_end(self, ev: event.Event) -> None:
                self.depth -= 1
                if self.depth == 0:
                    name = _name(ev.data["dispatcher"])
                    report.note(f"compiled {name} in {time.perf_counter() - self.started:.1f} s")

        with event.install_listener("numba:compile", _Listener()):
            yield


def _name(dispatcher: Any) -> str:
    f = dispatcher.py_func
    return f"{f.__module__}.{f.__qualname__}"


def _describe(dispatcher: Any) -> str:
    """The compiled function's name, with an estimate for the loops (the functions that are
    not inlined into others; their compile times: ``benchmarks/bench_startup.py``)."""
    name = _name(dispatcher)
    opts = getattr(dispatcher, "targetoptions", {})
    if opts.get("inline", "never") == "always":
        return name
    return f"{name} (first run after an install or an update, up to a minute; cached afterwards)"


def as_progress(progress: "Progress | bool | None", stream: TextIO | None = None) -> Progress:
    """``progress`` as a :class:`Progress`: None or False silent, True on ``stream`` (stderr
    when None), a :class:`Progress` as it is."""
    if isinstance(progress, Progress):
        return progress
    if progress is None or progress is False:
        return Progress.silent()
    if progress is True:
        if stream is None:
            import sys

            stream = sys.stderr
        return Progress(stream)
    raise PendubotError(f"progress must be a Progress, True, False or None, got {progress!r}")
