"""The playground's server: one :class:`~pendubot.serve.session.Session` per websocket.

Built on aiohttp alone: one well-kept package gives the HTTP server, the websockets and the
client that the tests and the benchmark use (Starlette would need uvicorn, a websocket
library and httpx for the same).  Each connected page gets a session that an asyncio task
advances in real time, a chunk of :data:`TICK` seconds at a time; the compiled chunk runs in a
small thread pool so that the event loop keeps serving the other pages.  A closed page's task
and session are dropped at once.  Nothing a page sends is used as a path: downloads are built
in memory from the session named by its random id.

Routes: ``/`` (the page), ``/static/*`` (its script and style, shipped in the package),
``/ws`` (the session; messages in :mod:`pendubot.serve.protocol`), ``/download/{id}/
trajectory.csv`` and ``/download/{id}/metrics.json`` (the run so far, as ``pendubot simulate
--out`` writes them), ``/api/status`` (open sessions).
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable
from urllib.parse import urlsplit

from aiohttp import WSMsgType, web

from ..control.registry import CONTROLLERS
from ..errors import PendubotError
from ..model.params import PARAM_FIELDS, PendubotParams
from ..runfiles import METRICS_FILE, TRAJECTORY_FILE
from .protocol import (INITIAL_STATES, PUSH_LIMITS, SETTINGS_SCHEMA, Command, parse_message)
from .session import DT, FRAME_EVERY, MAX_RUN_TIME, RECORD_EVERY, DesignCache, Session

__all__ = ["create_app", "serve", "TICK", "STATIC_DIR", "DEFAULT_HOST", "DEFAULT_PORT",
           "MAX_SESSIONS"]

#: Wall-clock seconds between two chunks of a running session (5 frames each).
TICK = 0.1
#: A session further behind real time than this [s] drops the lag instead of catching up.
MAX_LAG = 0.5
#: The page's files (package data).
STATIC_DIR = Path(__file__).resolve().parent / "static"
#: Most sessions open at once; a page beyond is refused (HTTP 503) rather than slowing all.
MAX_SESSIONS = 64
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8050

_TABLE1 = PendubotParams()

_SESSIONS = web.AppKey("sessions", dict)
_DESIGNS = web.AppKey("designs", DesignCache)
_EXECUTOR = web.AppKey("executor", ThreadPoolExecutor)
_BLAS_LIMIT = web.AppKey("blas_limit", object)
_WARMUP = web.AppKey("warmup", asyncio.Future)


@dataclass(eq=False)
class _Live:
    """A connected page: its session, socket and run state."""

    sid: str
    session: Session
    ws: web.WebSocketResponse
    running: bool = True
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    anchor: tuple[float, float] | None = None  # (wall time, simulated time) of the last start
    task: asyncio.Task | None = None


async def _in_pool(request_app: web.Application, fn: Callable, *args: Any) -> Any:
    return await asyncio.get_running_loop().run_in_executor(request_app[_EXECUTOR], fn, *args)


def _controllers() -> list[dict[str, str]]:
    # Read at every page load, so a controller registered after start-up is offered too.
    return [{"name": name, "summary": summary}
            for name, summary in CONTROLLERS.summaries().items()]


async def _send(live: _Live, message: dict[str, Any]) -> bool:
    """Send to the page; False if it has gone."""
    if live.ws.closed:
        return False
    try:
        await live.ws.send_json(message)
        return True
    except (ConnectionError, RuntimeError):
        return False


def _state(live: _Live) -> dict[str, Any]:
    return {"type": "state", "running": live.running, **live.session.state()}


async def _run(app: web.Application, live: _Live) -> None:
    """Advance ``live.session`` in real time while it runs; send its frames."""
    loop = asyncio.get_running_loop()
    next_tick = loop.time()
    while not live.ws.closed:
        next_tick += TICK
        await asyncio.sleep(max(0.0, next_tick - loop.time()))
        if loop.time() - next_tick > TICK:  # this task fell behind: no burst of chunks
            next_tick = loop.time()
        if not live.running:
            continue
        async with live.lock:
            now = loop.time()
            if live.anchor is None:
                live.anchor = (now - TICK, live.session.t)
            lag = live.anchor[1] + (now - live.anchor[0]) - live.session.t
            if lag > MAX_LAG:  # the machine cannot keep up: go on at its pace
                live.anchor = (now - TICK, live.session.t)
                lag = TICK
            try:
                frames = await _in_pool(app, live.session.advance, int(lag / DT))
            except PendubotError as exc:  # e.g. a user's controller that fails mid-run
                live.running = False
                await _send(live, {"type": "error", "message": str(exc)})
                await _send(live, _state(live))
                continue
            except Exception as exc:  # a bug: say so on this page, keep the server up
                live.running = False
                print(f"pendubot serve: session {live.sid[:6]}: {type(exc).__name__}: {exc}",
                      file=sys.stderr, flush=True)
                await _send(live, {"type": "error", "message": f"the run stopped: "
                                   f"{type(exc).__name__}: {exc}"})
                await _send(live, _state(live))
                continue
            status = live.session.status
        if frames["t"] and not await _send(live, {"type": "frames", **frames}):
            return
        if status != "ok":
            live.running = False
            await _send(live, _state(live))


async def _handle(app: web.Application, live: _Live, cmd: Command) -> None:
    """Carry out one checked command; a PendubotError goes back to this page only."""
    if cmd.type == "ping":
        await _send(live, {"type": "pong", "t": live.session.t})
        return
    if cmd.type == "pause":
        live.running = False
    elif cmd.type == "start":
        if live.session.status != "ok":
            raise PendubotError(f"the run has stopped ({live.session.status}); reset to run again")
        live.running, live.anchor = True, None
    elif cmd.type == "push":
        async with live.lock:
            live.session.push(cmd.args["amplitude"], cmd.args["duration"])
            t = live.session.t
        await _send(live, {"type": "pushed", "t": t, **cmd.args})
        return
    elif cmd.type in ("reset", "set"):
        await _send(live, {"type": "busy"})
        async with live.lock:
            if cmd.type == "reset":
                await _in_pool(app, live.session.reset)
            else:
                await _in_pool(app, live.session.update, cmd.args["settings"])
            live.anchor = None
    await _send(live, _state(live))


def _same_origin(request: web.Request) -> bool:
    """A websocket from another site's page is refused (browsers send ``Origin``)."""
    origin = request.headers.get("Origin")
    return origin is None or urlsplit(origin).netloc == request.host


async def _ws(request: web.Request) -> web.StreamResponse:
    if not _same_origin(request):
        raise web.HTTPForbidden(text="cross-origin websocket refused")
    app = request.app
    if len(app[_SESSIONS]) >= MAX_SESSIONS:
        raise web.HTTPServiceUnavailable(text=f"the playground has {MAX_SESSIONS} sessions "
                                              "open; close a tab")
    ws = web.WebSocketResponse(max_msg_size=1 << 20, heartbeat=30.0)
    await ws.prepare(request)
    sid = secrets.token_urlsafe(16)
    session = await _in_pool(app, lambda: Session(app[_DESIGNS], seed=secrets.randbelow(2**31)))
    live = _Live(sid, session, ws)
    app[_SESSIONS][sid] = live
    try:
        await _send(live, {
            "type": "hello", "session": sid, "controllers": _controllers(),
            "settings": session.settings.to_dict(), "initial_states": {
                k: list(v) for k, v in INITIAL_STATES.items()},
            "settings_known": list(SETTINGS_SCHEMA), "params": list(PARAM_FIELDS),
            # drawing only: link 2 is drawn 2 lc2 long (Table 1 gives no l2)
            "geometry": {"l1": _TABLE1.l1, "l2": 2 * _TABLE1.lc2}, "push_limits": PUSH_LIMITS,
            "frame_dt": DT * RECORD_EVERY * FRAME_EVERY, "tick": TICK,
            "max_run_time": MAX_RUN_TIME, "downloads": {
                "csv": f"/download/{sid}/{TRAJECTORY_FILE}",
                "json": f"/download/{sid}/{METRICS_FILE}"}})
        await _send(live, _state(live))
        live.task = asyncio.create_task(_run(app, live))
        async for msg in ws:
            if msg.type == WSMsgType.TEXT:
                try:
                    await _handle(app, live, parse_message(msg.data))
                except PendubotError as exc:
                    await _send(live, {"type": "error", "message": str(exc)})
                    await _send(live, _state(live))
            elif msg.type == WSMsgType.BINARY:
                await _send(live, {"type": "error", "message": "messages are JSON text"})
            elif msg.type == WSMsgType.ERROR:
                break
    finally:
        if live.task is not None:
            live.task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await live.task
        app[_SESSIONS].pop(sid, None)
        if not ws.closed:
            await ws.close()
    return ws


async def _download(request: web.Request) -> web.StreamResponse:
    live = request.app[_SESSIONS].get(request.match_info["sid"])
    name = request.match_info["name"]
    if live is None or name not in (TRAJECTORY_FILE, METRICS_FILE):
        raise web.HTTPNotFound(text="no such session or file")
    async with live.lock:
        csv_text, json_text = await _in_pool(request.app, live.session.files)
    text, kind = (csv_text, "text/csv") if name == TRAJECTORY_FILE else (json_text,
                                                                         "application/json")
    return web.Response(text=text, content_type=kind, headers={
        "Content-Disposition": f'attachment; filename="{name}"', "Cache-Control": "no-store"})


async def _index(request: web.Request) -> web.StreamResponse:
    return web.FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-store"})


async def _status(request: web.Request) -> web.StreamResponse:
    sessions = request.app[_SESSIONS]
    return web.json_response({"sessions": len(sessions),
                              "running": sum(1 for s in sessions.values() if s.running),
                              "controllers": _controllers()})


async def _startup(app: web.Application) -> None:
    # One BLAS thread per call: the designs' small matrices gain nothing from more, and
    # spinning BLAS threads of concurrent sessions slow each other down by orders of magnitude.
    from threadpoolctl import threadpool_limits
    app[_BLAS_LIMIT] = threadpool_limits(limits=1)
    # Build the default design and load the compiled loop while the address is printed.
    app[_WARMUP] = asyncio.ensure_future(_in_pool(app, lambda: Session(app[_DESIGNS])))


async def _cleanup(app: web.Application) -> None:
    app[_WARMUP].cancel()
    with contextlib.suppress(BaseException):
        await app[_WARMUP]
    for live in list(app[_SESSIONS].values()):
        await live.ws.close()
    app[_EXECUTOR].shutdown(wait=False, cancel_futures=True)
    app[_BLAS_LIMIT].restore_original_limits()


def create_app(*, workers: int = 2) -> web.Application:
    """The playground's aiohttp application (routes in the module docstring).

    Parameters
    ----------
    workers : int
        Threads that run the compiled chunks and the designs.
    """
    app = web.Application(client_max_size=1 << 16)
    app[_SESSIONS] = {}
    app[_DESIGNS] = DesignCache()
    app[_EXECUTOR] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="pendubot-serve")
    app.router.add_get("/", _index)
    app.router.add_get("/ws", _ws)
    app.router.add_get("/api/status", _status)
    app.router.add_get("/download/{sid}/{name}", _download)
    app.router.add_static("/static", STATIC_DIR, follow_symlinks=False)
    app.on_startup.append(_startup)
    app.on_cleanup.append(_cleanup)
    return app


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
          ready: Callable[[str], None] = print) -> None:
    """Run the playground on ``host:port`` until interrupted; ``ready(url)`` once listening.

    Raises
    ------
    PendubotError
        If the address cannot be listened on.
    """

    async def main() -> None:
        runner = web.AppRunner(create_app(), handle_signals=False)
        await runner.setup()
        try:
            site = web.TCPSite(runner, host, port)
            try:
                await site.start()
            except OSError as exc:
                raise PendubotError(f"cannot listen on {host}:{port}: "
                                    f"{exc.strerror or exc}") from None
            bound = runner.addresses[0]
            shown = f"[{bound[0]}]" if ":" in str(bound[0]) else bound[0]
            ready(f"http://{shown}:{bound[1]}/")
            await asyncio.Event().wait()
        finally:
            await runner.cleanup()

    asyncio.run(main())
