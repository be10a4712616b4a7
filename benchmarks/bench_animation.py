"""Rendering time and file sizes of the animations.

Run with ``.venv/bin/python benchmarks/bench_animation.py`` (``--quick``: 5 s instead of 20).
Target: 20 s of the TS closed loop at 30 fps (600 frames) well under a minute. Prints one
table: frames, wall time (drawing and encoding), the CPU time of this process (ffmpeg's own
is not counted; on a busy machine the CPU time is the better guide to an idle one's wall
time: the rendering is single-threaded), per frame, and file size, for a GIF and an
MP4 of one run and for the side-by-side GIF of every controller (the ``compare --animate``
file), and for the short GIFs that ``reproduce`` embeds.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import pendubot as pb
from pendubot.analysis.compare import compare_controllers
from pendubot.analysis.scenario import Scenario
from pendubot.report.animations import GIF_DPI, GIF_FPS, GIF_SECONDS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    duration = 5.0 if args.quick else 20.0
    plant = pb.Pendubot()
    t0 = time.perf_counter()
    res = pb.simulate(plant, pb.TSFuzzyRegulator.paper(plant), duration=duration,
                      record_every=20)
    cmp = compare_controllers(base=Scenario(duration=duration), scenarios=("nominal",))
    print(f"simulations: {time.perf_counter() - t0:.1f} s")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, target, kw in (
                ("TS, GIF, 30 fps", res, {}),
                ("TS, MP4, 30 fps", res, {}),
                ("all controllers side by side, GIF, 15 fps", None, {"fps": 15, "dpi": 80}),
                ("reproduce's GIF (first 5 s, 15 fps)", res,
                 {"fps": GIF_FPS, "stop": GIF_SECONDS, "dpi": GIF_DPI})):
            suffix = ".mp4" if "MP4" in name else ".gif"
            runs = target if target is not None else {
                c: cmp.results["nominal", c] for c in cmp.controllers}
            c0 = time.process_time()
            info = pb.animate(runs, Path(tmp) / f"a{len(rows)}{suffix}", **kw)
            rows.append((name, info, time.process_time() - c0))
    print(f"\n{duration:g} s runs; machine load matters (2 cores shared)\n")
    print("| animation | frames | wall [s] | CPU of this process [s] | CPU ms / frame | "
          "size [KiB] |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, info, cpu in rows:
        print(f"| {name} | {info.frames} | {info.render_seconds:.1f} | {cpu:.1f} | "
              f"{1000 * cpu / info.frames:.0f} | {info.size_bytes / 1024:.0f} |")


if __name__ == "__main__":
    main()
