"""Write ``docs/img/see_it_move.gif``, the README's example animation.

Run from the repository root: ``.venv/bin/python docs/make_animation.py``. The exact
regulator (``exact``) on the paper's scenario, its first 5 s at 15 frames per second, in
real time (the same as ``pendubot simulate --controller exact --duration 5 --out run`` then
``pendubot animate run --out see_it_move.gif --fps 15 --dpi 70``).
"""

from __future__ import annotations

from pathlib import Path

import pendubot as pb
from pendubot.control import make_controller


def main() -> None:
    plant = pb.Pendubot()
    design = make_controller("exact", plant, pb.Exosystem.sine())
    res = pb.simulate(plant, design, duration=5.0, record_every=20)
    out = Path(__file__).resolve().parent / "img" / "see_it_move.gif"
    info = pb.animate(res, out, fps=15, dpi=70)
    print(f"wrote {info.path}: {info.frames} frames, {info.size_bytes / 1024:.0f} KiB, "
          f"{info.render_seconds:.1f} s")


if __name__ == "__main__":
    main()
