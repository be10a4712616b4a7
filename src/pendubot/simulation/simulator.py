"""``Simulator``: one closed loop that runs in pieces, for agents, live views and users' loops."""

from __future__ import annotations

import math

import numpy as np

from ..control.protocol import LawBinding
from ..errors import MAX_STEPS, PendubotError, require_finite
from ..model import Pendubot, named_state
from . import kernel as _k
from .chunks import FIRST_CHUNK, Chunks
from .disturbance import Disturbance
from .imperfections import Imperfections
from .loops import loops_for
from .result import Result
from .simulate import (DEFAULTS, RunSetup, check_trajectory_memory, prepare_run,
                       result_from_arrays, step_count)

__all__ = ["Simulator"]

#: "No second half" for an open-ended run (its accumulators stay zero).
_NO_HALF = 1 << 62


class Simulator:
    """The closed loop of :func:`pendubot.simulate`, advanced step by step or chunk by chunk.

    Running in pieces gives the bits of one uninterrupted :func:`~pendubot.simulate` run: the
    law state, exosystem, noise generators, filters, delay line and accumulators all carry
    over.  The controller may be anything :func:`pendubot.control.protocol.bind` takes.

    Parameters
    ----------
    plant : Pendubot
        The plant integrated.
    controller
        A design, a :class:`pendubot.Controller`, a numba law or a function ``(t, x) -> u``.
    dt : float
        Fixed step [s].
    method : {"euler", "rk4"}
        Integrator.
    imperfections : Imperfections, optional
        Sensors and actuator (:class:`pendubot.Imperfections`).
    disturbance : Disturbance, optional
        Shoulder-torque pulses (times from the reset).
    record_every : int
        Keep every ``record_every``-th step in :meth:`result`'s trajectory.
    max_speed : float
        Divergence threshold [rad/s].
    horizon : float, optional
        Planned length of the run [s]: the metrics' "second half" is then the same as
        :func:`~pendubot.simulate`'s for that duration; without it, it is computed from
        the recorded rows.
    x0 : array_like (4,) or {"upright", "hanging"}
        Initial state of :meth:`reset`.

    Examples
    --------
    >>> import pendubot as pb
    >>> sim = pb.Simulator(pb.Pendubot(), pb.OpenLoop(0.0), dt=1e-3)
    >>> sim.reset(x0="hanging")
    >>> sim.apply(0.5, 100)      # hold 0.5 N m for 100 steps
    >>> sim.run(1.0)             # then the controller for 1 s
    >>> res = sim.result()
    """

    def __init__(self, plant: Pendubot, controller, dt: float = DEFAULTS["dt"],
                 method: str = DEFAULTS["method"], imperfections: Imperfections | None = None,
                 disturbance: Disturbance | None = None,
                 record_every: int = DEFAULTS["record_every"],
                 max_speed: float = DEFAULTS["max_speed"], horizon: float | None = None,
                 x0=DEFAULTS["x0"]) -> None:
        n = None if horizon is None else step_count(horizon, dt)
        setup = prepare_run(plant, controller, n, dt, method, x0, disturbance, imperfections,
                            max_speed, record_every)
        self._init(plant, setup)

    @classmethod
    def _from_setup(cls, plant: Pendubot, setup: RunSetup) -> "Simulator":
        sim = cls.__new__(cls)
        sim._init(plant, setup)
        return sim

    def _init(self, plant: Pendubot, setup: RunSetup) -> None:
        b: LawBinding = setup.binding
        self._plant = plant
        self._p = plant.p  # the parameter array (``Pendubot.p`` builds a new one at each access)
        self._setup = setup
        self._b = b
        law = b.law if b.law is not None else _k.external_law
        self._loops = loops_for(law, b.lane_law, b.arity if b.law is not None else 7)
        ref = b.reference
        self._Phi = ref.transition(setup.dt)
        self._Q = ref.Q.copy()
        self._half = _NO_HALF if setup.n_steps is None else setup.n_steps // 2
        self._x0 = setup.x0
        self._seed_rng = setup.rng
        self.reset()

    # -- state -----------------------------------------------------------------------------
    def reset(self, x0=None, seed: int | None = None) -> None:
        """Start again at ``t = 0`` from ``x0`` (the constructor's by default); ``seed``
        replaces the imperfections' noise seed."""
        from ..model import as_state

        if x0 is not None:
            x0 = named_state(x0)
            x0 = as_state(x0, "initial state x0")
            _check_angles(x0)
            self._x0 = x0
        if seed is not None:
            imp = Imperfections() if self._setup.imperfections is None else \
                self._setup.imperfections
            self._seed_rng = Imperfections(**{**vars_of(imp), "seed": seed}).rng_state()
        s, b = self._setup, self._b
        x0 = self._x0
        self._S = np.zeros(_k.N_S)
        self._S[:4] = x0
        self._I = np.zeros(_k.N_I, dtype=np.int64)
        self._I[_k.I_KDIV] = -1
        self._xm = x0.copy()
        self._w = b.reference.w0.copy()
        self._wn = np.empty_like(self._w)
        self._z = b.z0.copy()
        self._ring = np.empty(_k.ring_length(s.imp))
        _k.fill_ring(self._ring, s.imp, x0)
        self._rng = self._seed_rng.copy()
        self._acc = _k.initial_accumulators(x0)
        self._rec = np.empty((0 if s.record_every is None else 1024, _k.N_REC))
        self._pulses = s.pulses.copy()
        if b.reset is not None:
            b.reset()

    @property
    def t(self) -> float:
        """Time [s] of the current state."""
        return self._I[_k.I_K] * self._setup.dt

    @property
    def steps(self) -> int:
        """Steps taken since the reset."""
        return int(self._I[_k.I_K])

    @property
    def x(self) -> np.ndarray:
        """Current plant state ``[q1, q2, dq1, dq2]`` (a copy)."""
        return self._S[:4].copy()

    @property
    def status(self) -> str:
        """``"ok"`` or ``"diverged"`` (a diverged run takes no more steps)."""
        return "ok" if self._I[_k.I_STATUS] == _k.STATUS_OK else "diverged"

    # -- advancing -------------------------------------------------------------------------
    def step(self, n: int = 1) -> "Simulator":
        """Advance ``n`` steps of ``dt``."""
        self._advance(self.steps + _count("n", n))
        return self

    def run(self, duration: float) -> "Simulator":
        """Advance by ``duration`` seconds (a whole number of steps)."""
        self._advance(self.steps + step_count(duration, self._setup.dt))
        return self

    def apply(self, u: float, n: int = 1) -> "Simulator":
        """Command the shoulder torque ``u`` [N m] instead of the controller for ``n`` steps
        (the actuator imperfections and the disturbance still act)."""
        u = require_finite("torque u", u)
        self._advance(self.steps + _count("n", n), command=u)
        return self

    def push(self, amplitude: float, duration: float = 0.2) -> "Simulator":
        """Add a shoulder-torque pulse of ``amplitude`` [N m] from now for ``duration`` [s]."""
        a = require_finite("push amplitude", amplitude)
        d = require_finite("push duration", duration)
        if d <= 0:
            raise PendubotError(f"push duration must be > 0, got {duration!r}")
        self._pulses = np.vstack([self._pulses, [[self.t, self.t + d, a]]])
        return self

    def _advance(self, k_end: int, command: float | None = None) -> None:
        if k_end > MAX_STEPS:
            raise PendubotError(f"a run of {k_end} steps is more than the {MAX_STEPS:.3g} "
                                f"(2**53) a run can count")
        if command is not None or self._b.python is not None:
            self._advance_external(k_end, command)
        else:
            self._advance_compiled(k_end)
        self._check_user_command()

    def _advance_compiled(self, k_end: int) -> None:
        """The compiled law: the loop in pieces of about 0.1 s (:class:`Chunks`), so that a
        signal is seen between pieces."""
        chunks = Chunks(FIRST_CHUNK)
        I = self._I
        while I[_k.I_STATUS] == _k.STATUS_OK and I[_k.I_K] < k_end:
            before = int(I[_k.I_K])
            stop = min(k_end, before + chunks.size)
            chunks.start()
            self._ensure_rows(stop)
            self._call(self._args(stop, False, False))
            chunks.done(int(I[_k.I_K]) - before)

    def _advance_external(self, k_end: int, command: float | None) -> None:
        """A Python law (or :meth:`apply`'s ``command``): the compiled loop returns at each
        controller sample for the command.  This loop runs once per sample, so it keeps to
        locals and calls the compiled loop's machine code directly after the first call."""
        self._ensure_rows(k_end)
        I, S, xm, w = self._I, self._S, self._xm, self._w
        args = self._args(k_end, False, True)
        python = self._b.python if command is None else None
        dt = self._setup.dt
        call = None
        while I[_k.I_STATUS] == _k.STATUS_OK and I[_k.I_K] < k_end:
            if call is None:
                code = self._call(args)
                call = _machine_code(self._loops.advance)
            else:
                code = call(*args)
            if code == _k.CODE_NEED_U:
                if python is None:
                    S[_k.S_U] = command
                else:
                    try:
                        S[_k.S_U] = python(int(I[_k.I_K]) * dt, xm.copy(), w.copy())
                    except PendubotError as exc:
                        exc.partial = self._result(final=False)
                        raise

    def _args(self, k_end: int, final: bool, external: bool, state: tuple | None = None
              ) -> tuple:
        """The compiled loop's arguments; ``state`` = ``(rec, S, I, xm, w, z, ring, rng,
        acc)``, the simulator's own arrays by default."""
        s = self._setup
        rec, S, I, xm, w, z, ring, rng, acc = (
            (self._rec, self._S, self._I, self._xm, self._w, self._z, self._ring, self._rng,
             self._acc) if state is None else state)
        inputs = _k.LoopInputs(self._p, self._b.theta, self._Phi, self._Q, s.dt, s.method,
                               self._pulses, s.max_speed, s.imp,
                               1 if s.record_every is None else s.record_every, self._half)
        return (inputs, _k.LoopState(rec, S, I, xm, w, self._wn, z, ring, rng, acc), k_end,
                final, external)

    def _call(self, args: tuple) -> int:
        try:
            return self._loops.advance(*args)
        except Exception as exc:
            from numba.core.errors import NumbaError

            if isinstance(exc, NumbaError):
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise PendubotError(f"controller {self._b.name}: its numba law cannot run in "
                                    f"the loop (a law takes (theta, t, x, trig, w, z, h) or "
                                    f"(t, x) and returns a float): {first}") from None
            raise

    def _check_user_command(self) -> None:
        if self._b.user and self.status == "diverged" and not math.isfinite(self._S[_k.S_U]):
            exc = PendubotError(f"controller {self._b.name} returned {self._S[_k.S_U]} at "
                                f"t = {self._I[_k.I_KDIV] * self._setup.dt:.6g} s")
            exc.partial = self._result(final=False)
            raise exc

    def _ensure_rows(self, k_end: int) -> None:
        r = self._setup.record_every
        if r is None:
            return
        need = k_end // r + 1
        if need > self._rec.shape[0]:
            rows = max(need, 2 * self._rec.shape[0])
            check_trajectory_memory(rows)
            rec = np.empty((rows, _k.N_REC))
            n = int(self._I[_k.I_NREC])
            rec[:n] = self._rec[:n]
            self._rec = rec

    # -- results ---------------------------------------------------------------------------
    def result(self) -> Result:
        """The run since the reset as a :class:`pendubot.Result`, with the row of the current
        state (whose controller sample is evaluated on copies of the state: a Python
        controller is called once more for it)."""
        return self._result(final=True)

    def _result(self, final: bool, in_place: bool = False) -> Result:
        """The result; ``final``: with the row of the current state, computed on copies of
        the state unless ``in_place`` (the run is over: :func:`pendubot.simulate`)."""
        s = self._setup
        S, I, xm, w = self._S, self._I, self._xm, self._w
        z, ring, rng, acc = self._z, self._ring, self._rng, self._acc
        if not in_place:
            S, I, xm, w = S.copy(), I.copy(), xm.copy(), w.copy()
            z, ring, rng, acc = z.copy(), ring.copy(), rng.copy(), acc.copy()
        rec = self._rec
        if final and self.status == "ok":
            self._ensure_rows(self.steps)
            rec = self._rec if in_place else self._rec.copy()
            ext = self._b.python is not None
            args = self._args(self.steps, True, ext, (rec, S, I, xm, w, z, ring, rng, acc))
            if self._call(args) == _k.CODE_NEED_U:
                S[_k.S_U] = self._b.python(self.t, xm.copy(), w.copy())
                self._call(args)
        n_rec = int(I[_k.I_NREC])
        # the planned duration (a diverged run keeps it: its figures span it); an open-ended
        # run's is how far it went
        config = s.config if s.n_steps is not None else dict(s.config, duration=self.steps * s.dt)
        if self._half == _NO_HALF:
            _k.second_half_from_rows(acc, rec[:n_rec], self.steps, s.dt)
        return result_from_arrays(rec[:n_rec] if in_place else rec[:n_rec].copy(), acc,
                                  int(I[_k.I_STATUS]),
                                  int(I[_k.I_KDIV]), s.dt, config)


def _machine_code(dispatcher):
    """The machine code's entry point of a numba dispatcher compiled for one signature (a call
    without the dispatcher's type matching, about 0.6 us less per call); else the dispatcher."""
    overloads = dispatcher.overloads
    if len(overloads) == 1:
        return next(iter(overloads.values())).entry_point
    return dispatcher


def vars_of(imp: Imperfections) -> dict:
    """The fields of an :class:`Imperfections` as keyword arguments."""
    from dataclasses import fields

    return {f.name: getattr(imp, f.name) for f in fields(imp)}


def _count(name: str, n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise PendubotError(f"{name} must be a whole number >= 0, got {n!r}")
    return int(n)


def _check_angles(x0: np.ndarray) -> None:
    if max(abs(x0[0]), abs(x0[1])) > _k.MAX_ANGLE:
        raise PendubotError(f"initial angles must lie within +-{_k.MAX_ANGLE:g} rad, got "
                            f"{x0[0]:g}, {x0[1]:g}")
