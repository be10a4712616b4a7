"""How many steps one call of a compiled loop runs, so that a long run returns to Python often.

Python runs its signal handlers (Ctrl-C's ``KeyboardInterrupt``, the CLI's SIGTERM) only
between calls of compiled code, so a long run is cut into pieces sized from the measured
speed: about :data:`PERIOD` seconds each, whatever the law's cost per step or the machine's
load.  The loops are resumable, so the pieces give the bits of one uninterrupted call.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

__all__ = ["PERIOD", "FIRST_CHUNK", "Chunks"]

#: Target seconds of one call (a signal is to stop any command within 1 s).
PERIOD = 0.1
#: Steps of a run's first call of the compiled loop; later calls are sized from the measured
#: speed, so that Ctrl-C (SIGINT) stops a run promptly.
FIRST_CHUNK = 1 << 16


class Chunks:
    """Piece sizes of a run (steps, or steps times runs of a batch), adapted after each call.

    Parameters
    ----------
    first : int
        Size of the first piece (before any speed is known).
    least, most : int
        Bounds of a piece.
    period : float
        Target seconds per piece.
    """

    def __init__(self, first: int, least: int = 1000, most: int = 1 << 26,
                 period: float = PERIOD) -> None:
        self.size = int(min(most, max(least, first)))
        self.least, self.most, self.period = int(least), int(most), float(period)
        self._t0 = 0.0

    def start(self) -> None:
        """Call just before the compiled call."""
        self._t0 = time.perf_counter()

    def done(self, steps: int) -> None:
        """Call after it, with the steps it ran: sizes the next piece."""
        elapsed = time.perf_counter() - self._t0
        if steps <= 0:
            return
        if elapsed <= 0.0:
            grown = self.size * 4
        else:
            grown = int(steps * self.period / elapsed)
        # at most 4 times larger per piece (a first piece spent loading caches is slow)
        self.size = int(min(self.most, max(self.least, min(grown, 4 * self.size))))

    def pieces(self, end: int, start: int = 0) -> Iterator[tuple[int, int]]:
        """The pieces ``(k, k_end)`` of steps ``start .. end``, timed around each (at least one
        piece, which may be empty); the caller makes its call in the loop's body."""
        k = start
        while True:
            k_end = min(end, k + self.size)
            self.start()
            yield k, k_end
            self.done(k_end - k)
            if k_end >= end:
                return
            k = k_end
