"""Shared, session-scoped fixtures: the paper plant and designs, the symbolic reference model."""

from __future__ import annotations

import os

# The suite compiles without numba's IR inlining (about ten times faster to build, the same
# bits: tests/test_jit_inline.py compares both); PENDUBOT_INLINE=always runs it on the default.
os.environ.setdefault("PENDUBOT_INLINE", "never")

import pytest  # noqa: E402

import pendubot as pb  # noqa: E402
from reference_impl import SymbolicPendubot, derive_symbolic_pendubot


@pytest.fixture(scope="session")
def plant() -> pb.Pendubot:
    """The paper's plant (Table 1)."""
    return pb.Pendubot()


@pytest.fixture(scope="session")
def ts_paper(plant) -> pb.TSFuzzyRegulator:
    """The paper's TS design (five rules, LQR gains), built once per session."""
    return pb.TSFuzzyRegulator.paper(plant)


@pytest.fixture(scope="session")
def ts(ts_paper) -> pb.TSFuzzyRegulator:
    """Short name of :func:`ts_paper`."""
    return ts_paper


@pytest.fixture(scope="session")
def smc_paper(plant) -> pb.SlidingModeController:
    """The paper's sliding-mode design (c = 10, rho = -2, sign)."""
    return pb.SlidingModeController.paper(plant)


@pytest.fixture(scope="session")
def sym() -> SymbolicPendubot:
    """The from-first-principles sympy model (derived once per session, ~1.5 s)."""
    return derive_symbolic_pendubot()


@pytest.fixture
def seven_step_pieces(monkeypatch):
    """``install(module)``: that module's compiled loops go in pieces of 7 steps; returns the
    list into which the steps of each piece are appended as it ends."""
    from pendubot.simulation.chunks import Chunks

    def install(module) -> list[int]:
        pieces: list[int] = []

        class Seven(Chunks):
            def __init__(self, first: int, **kw) -> None:
                super().__init__(first, **kw)
                self.size = 7

            def done(self, steps: int) -> None:
                pieces.append(steps)

        monkeypatch.setattr(module, "Chunks", Seven)
        return pieces

    return install
