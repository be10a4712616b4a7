"""The playground's server without a browser: HTTP routes, the websocket session, bad input."""

from __future__ import annotations

import asyncio
import csv
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

aiohttp = pytest.importorskip("aiohttp", reason="the serve extra (aiohttp) is not installed")
from aiohttp.test_utils import TestClient, TestServer  # noqa: E402

import pendubot as pb  # noqa: E402
from pendubot.control.registry import CONTROLLERS  # noqa: E402
from pendubot.errors import PendubotError  # noqa: E402
from pendubot.runfiles import TRAJECTORY_COLUMNS  # noqa: E402
from pendubot.serve.app import STATIC_DIR, create_app  # noqa: E402
from pendubot.serve.protocol import parse_message  # noqa: E402

SRC = Path(__file__).resolve().parents[1] / "src"


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 240))


async def _client() -> TestClient:
    client = TestClient(TestServer(create_app(), host="127.0.0.1"))
    await client.start_server()
    return client


async def _next(ws, kind: str, timeout: float = 60.0) -> dict:
    """The next message of type ``kind`` (others skipped)."""
    while True:
        msg = await ws.receive_json(timeout=timeout)
        if msg["type"] == kind:
            return msg


async def _frames(ws, until_t: float) -> dict[str, list[float]]:
    """Collect frames until simulated time ``until_t``."""
    out: dict[str, list[float]] = {k: [] for k in ("t", "q1", "q2", "tau", "y_ref")}
    while not out["t"] or out["t"][-1] < until_t:
        msg = await _next(ws, "frames")
        for k in out:
            out[k].extend(msg[k])
    return out


def _paper_ts(duration: float, record_every: int = 20, **kw) -> pb.Result:
    plant = pb.Pendubot()
    design = pb.TSFuzzyRegulator.paper(plant, pb.Exosystem.sine())
    return pb.simulate(plant, design, duration=duration, record_every=record_every, **kw)


def test_page_and_assets_are_served_by_the_package_and_fetch_nothing_else():
    async def main():
        client = await _client()
        try:
            page = await client.get("/")
            assert page.status == 200
            html = await page.text()
            assets = re.findall(r'(?:src|href)="([^"]+)"', html)
            assert "/static/app.js" in assets and "/static/style.css" in assets
            for a in assets:
                if a.startswith(("data:", "#")):
                    continue
                assert a.startswith("/static/"), a
                r = await client.get(a)
                assert r.status == 200, a
        finally:
            await client.close()

    run(main())
    for f in STATIC_DIR.iterdir():  # no CDN, no remote font: no absolute URL at all
        text = f.read_text(encoding="utf-8")
        assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I), f.name
        assert "@import" not in text and "@font-face" not in text


def test_paths_outside_the_assets_are_not_served():
    async def main():
        client = await _client()
        try:
            for path in ("/static/../app.py", "/static/%2e%2e/app.py", "/static/..%2fapp.py",
                         "/static/%2e%2e/%2e%2e/__init__.py", "/download/x/../../etc/passwd",
                         "/download/nosuchsession/trajectory.csv", "/etc/passwd"):
                r = await client.get(path)
                assert r.status in (403, 404), (path, r.status)
                assert "import" not in await r.text()
        finally:
            await client.close()

    run(main())


def test_session_streams_frames_that_are_the_paper_run():
    async def main():
        client = await _client()
        try:
            ws = await client.ws_connect("/ws")
            hello = await _next(ws, "hello")
            assert [c["name"] for c in hello["controllers"]] == list(CONTROLLERS)
            assert hello["settings"]["controller"] == "ts"
            state = await _next(ws, "state")
            assert state["running"] is True  # the page opens already running
            f = await _frames(ws, 1.0)
            await ws.close()
            return f
        finally:
            await client.close()

    f = run(main())
    t = np.array(f["t"])
    assert t[0] == pytest.approx(0.0) and np.allclose(np.diff(t), 0.02)
    ref = _paper_ts(round(t[-1] + 0.02, 6))
    k = np.rint(t / 1e-3).astype(int)
    assert np.allclose(f["q2"], ref.q2[k], atol=1e-9)
    assert np.allclose(f["q1"], ref.q1[k], atol=1e-9)
    assert np.allclose(f["tau"], ref.tau[k], atol=1e-6)
    assert np.allclose(f["y_ref"], np.sin(2 * np.pi * t / 5), atol=1e-9)


def test_push_adds_the_pulse_to_tau_now():
    async def main():
        client = await _client()
        try:
            ws = await client.ws_connect("/ws")
            await _frames(ws, 0.3)
            await ws.send_json({"type": "push", "amplitude": 3.0, "duration": 0.2})
            pushed = await _next(ws, "pushed")
            f = await _frames(ws, pushed["t"] + 0.4)
            return pushed, f
        finally:
            await client.close()

    pushed, f = run(main())
    t0 = pushed["t"]
    ref = _paper_ts(round(t0 + 0.6, 6), disturbance=pb.Disturbance(
        (pb.TorquePulse(t0, 0.2, 3.0),)))
    nodist = _paper_ts(round(t0 + 0.6, 6))
    t = np.array(f["t"])
    k = np.rint(t / 1e-3).astype(int)
    assert np.allclose(f["tau"], ref.tau[k], atol=1e-6)
    assert np.allclose(f["q1"], ref.q1[k], atol=1e-9)
    inside = (t >= t0) & (t < t0 + 0.2)
    assert inside.any()
    # and it shows: tau leaves the undisturbed run's during the pulse
    jump = np.abs(np.array(f["tau"]) - nodist.tau[k])[inside]
    assert jump.max() > 0.2
    assert np.abs(np.array(f["q1"]) - nodist.q1[k]).max() > 1e-3


def test_switching_the_controller_goes_on_from_the_current_state():
    async def main():
        client = await _client()
        try:
            ws = await client.ws_connect("/ws")
            before = await _frames(ws, 0.5)
            await ws.send_json({"type": "set", "settings": {"controller": "smc"}})
            state = await _next(ws, "state")
            after = await _frames(ws, state["t"] + 0.3)
            return before, state, after
        finally:
            await client.close()

    before, state, after = run(main())
    assert state["settings"]["controller"] == "smc" and state["segments"] == 2
    assert state["t"] >= before["t"][-1]  # no reset: time goes on
    assert after["t"][0] > before["t"][-1] - 1e-9
    assert np.all(np.diff(after["t"]) > 0)


HOSTILE = [
    "not json",
    "[1, 2]",
    '{"type": 5}',
    '{"type": "rm -rf /"}',
    '{"type": "set", "settings": {"amplitude": "x"}}',
    '{"type": "set", "settings": {"amplitude": NaN}}',
    '{"type": "set", "settings": {"period": Infinity}}',
    '{"type": "set", "settings": {"amplitude": 1e308}}',
    '{"type": "push", "amplitude": 1, "duration": 1e9}',
    '{"type": "push", "amplitude": true, "duration": 0.1}',
    '{"type": "set", "settings": {"controller": "../../../../etc/passwd"}}',
    '{"type": "set", "settings": {"controller": "/tmp/pendubot-evil"}}',
    '{"type": "set", "settings": {"controller": "nope"}}',
    '{"type": "set", "settings": {"mismatch_param": "__class__"}}',
    '{"type": "set", "settings": {"x0": [1, 2]}}',
    '{"type": "set", "settings": {"x0": "1,2,3,4"}}',
    '{"type": "set", "settings": {"out": "/tmp/pendubot-evil"}}',
    '{"type": "set", "settings": [1]}',
    '{"type": "set"}',
    '{"type": "start", "path": "/etc/passwd"}',
    '{"type": "set", "settings": {"controller_rate": 333}}',
    "[" * 100_000 + "]" * 100_000,
    '{"type": "set", "settings": {"amplitude": "' + "9" * 50_000 + '"}}',
]


def test_hostile_messages_get_an_error_on_that_session_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)

    async def main():
        client = await _client()
        try:
            a = await client.ws_connect("/ws")
            b = await client.ws_connect("/ws")
            await _next(a, "hello")
            await _next(b, "hello")
            errors = []
            for text in HOSTILE:
                await a.send_str(text)
                errors.append((await _next(a, "error", timeout=30))["message"])
            await a.send_bytes(b"\x00\x01")
            errors.append((await _next(a, "error"))["message"])
            # a still works, and is still running the paper's run
            await a.send_json({"type": "ping"})
            await _next(a, "pong")
            fa = await _frames(a, 0.2)
            # b saw no error
            seen_b = []
            loop = asyncio.get_running_loop()
            end = loop.time() + 1.0
            while loop.time() < end:  # everything b has been sent meanwhile
                try:
                    msg = await b.receive_json(timeout=max(0.01, end - loop.time()))
                except asyncio.TimeoutError:
                    break
                seen_b.append(msg["type"])
            status = await (await client.get("/api/status")).json()
            return errors, fa, seen_b, status
        finally:
            await client.close()

    errors, fa, seen_b, status = run(main())
    assert len(errors) == len(HOSTILE) + 1 and all(isinstance(e, str) and e for e in errors)
    assert any("unknown controller" in e for e in errors)
    assert fa["t"]
    assert "error" not in seen_b and "frames" in seen_b
    assert status["sessions"] == 2
    assert list(tmp_path.iterdir()) == []
    assert not Path("/tmp/pendubot-evil").exists()


def test_protocol_checks_each_field():
    assert parse_message('{"type": "set", "settings": {"torque_limit": null}}').args == {
        "settings": {"torque_limit": None}}
    assert parse_message('{"type": "set", "settings": {"viscous_friction": [0.01, 0]}}').args[
        "settings"]["viscous_friction"] == (0.01, 0.0)
    for bad, word in (('{"type": "set", "settings": {"torque_noise": -1}}', "torque_noise"),
                      ('{"type": "push", "amplitude": 100, "duration": 0.1}', "amplitude"),
                      ('{"type": "set", "settings": {"initial": "sideways"}}', "initial")):
        with pytest.raises(PendubotError, match=word):
            parse_message(bad)


def test_download_is_what_simulate_writes(tmp_path):
    async def main():
        client = await _client()
        try:
            ws = await client.ws_connect("/ws")
            hello = await _next(ws, "hello")
            await _frames(ws, 0.5)
            await ws.send_json({"type": "pause"})
            state = await _next(ws, "state")
            while state["running"]:
                state = await _next(ws, "state")
            r_csv = await client.get(hello["downloads"]["csv"])
            r_json = await client.get(hello["downloads"]["json"])
            assert r_csv.status == 200 and r_json.status == 200
            assert "attachment" in r_csv.headers["Content-Disposition"]
            return await r_csv.text(), await r_json.json()
        finally:
            await client.close()

    csv_text, record = run(main())
    rows = list(csv.reader(io.StringIO(csv_text)))
    assert tuple(rows[0]) == TRAJECTORY_COLUMNS
    table = np.array(rows[1:], dtype=float)
    duration = record["config"]["duration"]
    assert table.shape[0] == record["trajectory"]["rows"] == round(duration / 0.02)
    ref = _paper_ts(duration, record_every=400)
    assert np.allclose(table, ref.table()[:-1], atol=1e-8)
    for key in ("mean_abs_error", "max_abs_error", "max_abs_tau", "q1_min", "q1_max"):
        assert record["metrics"][key] == pytest.approx(ref.metrics()[key], rel=1e-6), key
    # the same keys as the metrics.json of `pendubot simulate --out`
    out = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "pendubot", "simulate", "--controller", "ts",
                    "--duration", "0.1", "--out", str(out)], check=True, capture_output=True,
                   env={**os.environ, "PYTHONPATH": str(SRC)})
    cli = json.loads((out / "metrics.json").read_text())
    assert set(cli) <= set(record)
    assert set(cli["metrics"]) == set(record["metrics"])
    assert (out / "trajectory.csv").read_text().splitlines()[0] == ",".join(TRAJECTORY_COLUMNS)


def test_closed_session_is_freed_and_cross_origin_refused():
    async def main():
        client = await _client()
        try:
            ws = await client.ws_connect("/ws")
            await _next(ws, "hello")
            assert (await (await client.get("/api/status")).json())["sessions"] == 1
            await ws.close()
            for _ in range(100):
                if (await (await client.get("/api/status")).json())["sessions"] == 0:
                    break
                await asyncio.sleep(0.05)
            n = (await (await client.get("/api/status")).json())["sessions"]
            tasks = [t for t in asyncio.all_tasks() if t.get_coro().__name__ == "_run"]
            r = await client.get("/ws", headers={"Origin": "http://evil.example",
                                                 "Connection": "Upgrade", "Upgrade": "websocket",
                                                 "Sec-WebSocket-Version": "13",
                                                 "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})
            return n, tasks, r.status
        finally:
            await client.close()

    n, tasks, status = run(main())
    assert n == 0 and tasks == []
    assert status == 403


def test_cli_serve_prints_its_loopback_address():
    proc = subprocess.Popen([sys.executable, "-m", "pendubot", "serve", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(SRC)})
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m, line + proc.stderr.read() if proc.poll() is not None else line

        async def get():
            async with aiohttp.ClientSession() as s:
                async with s.get(f"http://127.0.0.1:{m.group(1)}/") as r:
                    return r.status, await r.text()

        status, html = run(get())
        assert status == 200 and "pendubot playground" in html
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    bad = subprocess.run([sys.executable, "-m", "pendubot", "serve", "--port", "70000"],
                         capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(SRC)})
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


def test_a_diverged_run_stops_where_simulate_says_and_a_bad_change_changes_nothing():
    from pendubot.serve.session import DesignCache, Session

    s = Session(DesignCache())
    with pytest.raises(PendubotError, match="whole number of steps"):
        s.update({"controller_rate": 333.0})
    assert s.settings.controller_rate is None and s.state()["segments"] == 1
    with pytest.raises(PendubotError, match="whole number of controller periods"):
        s.update({"controller_rate": 1000.0, "measurement_delay": 0.0015})
    assert s.settings.measurement_delay == 0.0 and s.settings.controller_rate is None
    s.update({"controller_rate": 1000.0, "measurement_delay": 0.002})
    assert s.settings.imperfections() == {"controller_rate": 1000.0,
                                          "measurement_delay": 0.002}
    s.update({"controller_rate": None, "measurement_delay": 0.0})
    s.update({"controller": "smc"})  # the paper's sliding mode: q1 runs away (README)
    while s.status == "ok" and s.t < 20:
        s.advance(2000)
    ref = pb.simulate(pb.Pendubot(), pb.SlidingModeController.paper(), duration=20.0,
                      record_every=20)
    assert s.status == "diverged" and ref.status == "diverged"
    assert s.state()["diverged_at"] == pytest.approx(ref.diverged_at, abs=1e-9)
    assert s.advance(2000)["t"] == []  # it stays stopped until a reset
    s.reset()
    assert s.status == "ok" and s.t == 0.0
