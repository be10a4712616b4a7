"""Digests of the bits of TS runs through every compiled path: ``python jit_digests.py`` prints
them as JSON (run with ``PENDUBOT_INLINE`` set to the mode to digest)."""

from __future__ import annotations

import hashlib
import json

import numpy as np

import pendubot as pb


def digests() -> dict[str, str]:
    """One sha256 per path: ideal Euler with the paper's pulses, every imperfection on a
    mismatched plant, RK4 (the single-run loop) and a lockstep batch (the packs; a run-by-run
    batch runs the single-run loop on each thread)."""
    plant = pb.Pendubot()
    real = pb.Pendubot(pb.PendubotParams().scaled({"m2": 1.1}))
    imp = pb.Imperfections(torque_limit=5.0, controller_rate=1000.0, encoder_counts=4096,
                           velocity_cutoff=200.0, torque_noise=0.05, angle_noise=0.001,
                           viscous_friction=(0.01, 0.0), input_delay=1e-3, actuator_lag=2e-3,
                           seed=1)
    ts = pb.control.make_controller("ts", plant)
    out = {}
    for tag, p, kw in (("ideal", plant, {}), ("imperfections", real, dict(imperfections=imp)),
                       ("rk4", plant, dict(method="rk4", dt=1e-3))):
        r = pb.simulate(p, ts, duration=1.0, disturbance=pb.Disturbance.paper(), **kw)
        h = hashlib.sha256(np.column_stack([r.t, r.x, r.u, r.tau, r.y_ref]).tobytes())
        h.update(repr(sorted(r.metrics().items())).encode())
        out[tag] = h.hexdigest()
    b = pb.simulate_batch([plant, real] * 16, ts, duration=0.5, lockstep=True)
    cols = [np.asarray(b.metrics[k], dtype=float) for k in b.metrics if k != "status"]
    out["lockstep batch"] = hashlib.sha256(np.column_stack(cols).tobytes()).hexdigest()
    return out


if __name__ == "__main__":
    print(json.dumps(digests()))
