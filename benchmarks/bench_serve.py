"""Load on the playground: many concurrent sessions, frames per second each.

Run with ``.venv/bin/python benchmarks/bench_serve.py`` (``--sessions N``, ``--seconds S``).
Starts ``pendubot serve --port 0`` on the loopback address, opens N websocket sessions at
once (each runs the paper's TS tracking, as a new page does), keeps them for S seconds and
prints, per session, the frames received per second (a frame is one arm pose: the server
sends one per 20 ms of simulated time, 50 per second in real time) and the simulated seconds
per wall second; then closes them all and checks that the server freed every session.

Target: 20 sessions on 2 cores keep >= 30 frames per second each.  Bounded: at most 200
sessions and 120 s; only 127.0.0.1 is contacted.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import aiohttp

ROOT = Path(__file__).resolve().parents[1]


async def session(base: str, seconds: float, start: asyncio.Event) -> dict:
    async with aiohttp.ClientSession() as http:
        async with http.ws_connect(base.replace("http", "ws") + "ws") as ws:
            await start.wait()
            t_wall0 = time.perf_counter()
            frames, t_first, t_last = 0, None, None
            while time.perf_counter() - t_wall0 < seconds:
                try:
                    msg = await ws.receive_json(timeout=max(0.05, seconds -
                                                            (time.perf_counter() - t_wall0)))
                except asyncio.TimeoutError:
                    break
                if msg["type"] == "frames" and msg["t"]:
                    if t_first is None:
                        t_first, t_wall_first = msg["t"][0], time.perf_counter()
                    frames += len(msg["t"])
                    t_last = msg["t"][-1]
                elif msg["type"] == "error":
                    raise RuntimeError(msg["message"])
            wall = time.perf_counter() - (t_wall_first if t_first is not None else t_wall0)
            return {"fps": frames / wall if wall > 0 else 0.0,
                    "realtime": (t_last - t_first) / wall if t_first is not None and wall > 0
                    else 0.0}


async def main_async(base: str, n: int, seconds: float) -> tuple[list[dict], int]:
    start = asyncio.Event()
    tasks = [asyncio.create_task(session(base, seconds, start)) for _ in range(n)]
    async with aiohttp.ClientSession() as http:
        for _ in range(600):  # wait until every session is open
            async with http.get(base + "api/status") as r:
                if (await r.json())["sessions"] == n:
                    break
            await asyncio.sleep(0.1)
        start.set()
        results = await asyncio.gather(*tasks)
        for _ in range(100):  # closed sessions are freed
            async with http.get(base + "api/status") as r:
                left = (await r.json())["sessions"]
            if left == 0:
                break
            await asyncio.sleep(0.05)
    return results, left


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    n, seconds = min(max(args.sessions, 1), 200), min(max(args.seconds, 1.0), 120.0)
    proc = subprocess.Popen([sys.executable, "-m", "pendubot", "serve", "--port", "0"],
                            stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    try:
        m = re.search(r"(http://127\.0\.0\.1:\d+/)", proc.stdout.readline())
        if not m:
            sys.exit("the server did not start")
        results, left = asyncio.run(main_async(m.group(1), n, seconds))
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    fps = [r["fps"] for r in results]
    rt = [r["realtime"] for r in results]
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; load average before: "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print(f"{n} concurrent sessions for {seconds:g} s (paper TS tracking, dt = 5e-5 Euler)")
    print(f"frames per second per session: min {min(fps):.1f}, median "
          f"{statistics.median(fps):.1f}, max {max(fps):.1f}  (target >= 30; the server sends 50)")
    print(f"simulated seconds per wall second: min {min(rt):.2f}, median "
          f"{statistics.median(rt):.2f}")
    print(f"sessions left open on the server after closing: {left} (expected 0)")
    print("met" if min(fps) >= 30 and left == 0 else "NOT met")


if __name__ == "__main__":
    main()
