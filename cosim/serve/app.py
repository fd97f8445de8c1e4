"""``cosim serve``: the browser workbench's web server (Starlette on uvicorn).

Routes: ``/`` the page, ``/static/*`` its files (uPlot shipped inside the package: no CDN),
``/api/*`` choices, runs, controls and overrides, ``/api/runs/ID/stream`` the WebSocket of
a run's decimated samples, ``/runs/ID/FILE`` the files of the runs it made, nothing else.

Safe by default: bound to a loopback address it needs nothing; bound to any other it
requires the token printed in its URL (``?token=``; the page keeps it in a cookie): 401
without one, 403 with a wrong one, for HTTP and WebSocket alike.
"""
from __future__ import annotations

import asyncio
import hashlib
import ipaddress
import json
import secrets
import sys
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, PlainTextResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from cosim import api
from cosim.serve import runs as runs_mod

STATIC = Path(__file__).resolve().parent / "static"
MAX_UPLOAD = 512 * 1024          # a scenario file: half a megabyte is a great deal of TOML
MAX_POINTS = 400                 # samples per WebSocket message at most: a slow page gets
SEND_EVERY_S = 0.05              # coarser data, never a backlog
COOKIE = "cosim_token"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def decimate(chunk: list, most: int = MAX_POINTS) -> list:
    """At most `most` samples of `chunk`, evenly spread, the first and the newest kept:
    what a page that fell behind gets instead of the backlog."""
    if len(chunk) <= most:
        return chunk
    return [chunk[round(i * (len(chunk) - 1) / (most - 1))] for i in range(most)]


class TokenGate:
    """ASGI middleware: every request and WebSocket carries the token (query or cookie)."""

    def __init__(self, app, token: Optional[str]):
        self.app, self.token = app, token

    async def __call__(self, scope, receive, send):
        if self.token is None or scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        from urllib.parse import parse_qs
        from http.cookies import SimpleCookie
        given = parse_qs(scope.get("query_string", b"").decode()).get("token", [None])[0]
        if given is None:
            for k, v in scope.get("headers", []):
                if k == b"cookie":
                    c = SimpleCookie()
                    c.load(v.decode("latin-1"))
                    if COOKIE in c:
                        given = c[COOKIE].value
        ok = given is not None and secrets.compare_digest(given, self.token)
        if ok:
            return await self.app(scope, receive, send)
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 4401 if given is None else 4403})
            return
        status = 401 if given is None else 403
        resp = PlainTextResponse("cosim serve: " + ("a token is required (the URL printed "
                                 "at start)" if status == 401 else "wrong token"), status)
        await resp(scope, receive, send)


class Workbench:
    """The server's state: its runs, the controller folders, the uploads."""

    def __init__(self, out: Path, controllers: Sequence = (), native: bool = True,
                 workers: Optional[int] = None):
        self.out = Path(out)
        self.native = native
        self.controller_dirs = [Path(d) for d in controllers]
        self.runs = runs_mod.Runs(self.out, workers)
        self.uploads: Dict[str, Path] = {}
        self._params: Dict[tuple, Any] = {}

    def controllers(self):
        return runs_mod.controller_files(self.controller_dirs)

    # -- HTTP handlers
    async def index(self, request: Request):
        resp = FileResponse(STATIC / "index.html")
        token = request.query_params.get("token")
        if token:
            resp.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return resp

    async def options(self, request: Request):
        return JSONResponse({
            "scenarios": {n: str(api.load(p).description) for n, p in
                          api.shipped_scenarios().items()},
            "uploads": sorted(self.uploads),
            "environments": list(api.ENVIRONMENTS),
            "controllers": sorted(self.controllers()),
            "workers": self.runs.workers})

    async def parameters(self, request: Request):
        q = request.query_params
        form = {"scenario": q.get("scenario"), "environment": q.get("environment") or None,
                "controller": q.get("controller") or None}
        key = tuple(form.values())
        try:
            if key not in self._params:
                choice = await asyncio.to_thread(runs_mod.choose, form, self.controllers(),
                                                 self.uploads, self.native)
                system = await asyncio.to_thread(api.prepare, choice.scenario)
                self._params[key] = runs_mod.parameters_of(system)
        except api.INPUT_ERRORS as exc:
            return JSONResponse({"error": api.one_line(exc)}, 400)
        return JSONResponse(self._params[key])

    async def start(self, request: Request):
        try:
            form = await request.json()
            if not isinstance(form, dict):
                raise ValueError
        except ValueError:
            return JSONResponse({"error": "the request is not a JSON object"}, 400)
        try:
            choice = await asyncio.to_thread(runs_mod.choose, form, self.controllers(),
                                             self.uploads, self.native)
        except api.INPUT_ERRORS as exc:
            return JSONResponse({"error": api.one_line(exc)}, 400)
        s = self.runs.start(choice)
        return JSONResponse({"id": s.id, "status": s.status,
                             "queued": s.status == "queued"
                             and self.runs.active() >= self.runs.workers})

    def _session(self, request: Request):
        return self.runs.sessions.get(request.path_params["id"])

    async def list_runs(self, request: Request):
        return JSONResponse([s.describe() for s in self.runs.sessions.values()])

    async def describe(self, request: Request):
        s = self._session(request)
        if s is None:
            return JSONResponse({"error": "no such run"}, 404)
        return JSONResponse(dict(s.describe(), meta=s.meta, names=s.steering.names))

    async def control(self, request: Request):
        s = self._session(request)
        if s is None:
            return JSONResponse({"error": "no such run"}, 404)
        action = request.path_params["action"]
        st = s.steering
        if action == "pause":
            st.pause()
            if s.status == "running":
                s.status = "paused"
        elif action == "resume":
            st.resume()
            if s.status == "paused":
                s.status = "running"
        elif action == "stop":
            st.stop()
        else:
            return JSONResponse({"error": f"{action!r}: expected pause, resume or stop"}, 400)
        return JSONResponse({"status": s.status})

    async def override(self, request: Request):
        s = self._session(request)
        if s is None:
            return JSONResponse({"error": "no such run"}, 404)
        try:
            body = await request.json()
            name, value = str(body["name"]), float(body["value"])
        except (ValueError, KeyError, TypeError):
            return JSONResponse({"error": "override: expected {name, value} with a number"},
                                400)
        targets = s.meta.get("targets", [])
        if name not in targets:
            return JSONResponse({"error": f"override: {name!r} cannot be steered in this run"
                                          f" (steerable: {', '.join(targets) or 'none'})"}, 400)
        if not value == value or abs(value) == float("inf"):
            return JSONResponse({"error": f"override: {name} = {value!r} is not finite"}, 400)
        s.steering.override(name, value)
        return JSONResponse({"queued": {"name": name, "value": value}})

    async def upload(self, request: Request):
        """A scenario file (.toml or .ssp) in the body, ?name=FILE: size-limited, then
        loaded as the command line would load it (an .ssp through the archive checks)."""
        name = Path(request.query_params.get("name") or "upload.toml").name
        suffix = Path(name).suffix.lower()
        if suffix not in (".toml", ".ssp"):
            return JSONResponse({"error": f"upload {name}: expected a .toml or .ssp "
                                          f"scenario file"}, 400)
        body = b""
        async for chunk in request.stream():
            body += chunk
            if len(body) > MAX_UPLOAD:
                return JSONResponse({"error": f"upload {name}: larger than "
                                              f"{MAX_UPLOAD // 1024} KiB"}, 413)
        digest = hashlib.sha256(body).hexdigest()[:12]
        folder = self.out / "uploads" / digest
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / name
        path.write_bytes(body)
        try:
            sc = await asyncio.to_thread(api.load, path)
        except api.INPUT_ERRORS as exc:
            return JSONResponse({"error": f"upload {name}: {api.one_line(exc)}"}, 400)
        key = f"upload:{digest}/{sc.name}"
        self.uploads[key] = path
        return JSONResponse({"scenario": key})

    async def run_file(self, request: Request):
        s = self._session(request)
        name = request.path_params["name"]
        if s is None or name not in s.files:  # its own files only: no path is ever built
            return PlainTextResponse("not found", 404)
        return FileResponse(s.files[name], filename=name)

    async def series(self, request: Request):
        """A finished run's record, decimated to at most 2000 rows (for an overlay)."""
        s = self._session(request)
        csv = s and next((p for n, p in s.files.items() if n.endswith(".csv")), None)
        if csv is None:
            return JSONResponse({"error": "no record (yet) for this run"}, 404)
        import numpy as np
        with open(csv, encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
        step = max(1, len(data) // 2000)
        names = [h.split(" [")[0] for h in header]
        return JSONResponse({"names": names, "data": data[::step].T.tolist()})

    # -- the live stream
    async def stream(self, ws: WebSocket):
        s = self.runs.sessions.get(ws.path_params["id"])
        await ws.accept()
        if s is None:
            await ws.send_json({"type": "error", "error": "no such run"})
            await ws.close()
            return
        s.clients += 1
        closed = asyncio.Event()

        async def reader():  # only to notice the page leaving
            try:
                while True:
                    await ws.receive_text()
            except (WebSocketDisconnect, RuntimeError):
                closed.set()
        task = asyncio.create_task(reader())
        try:
            while not s.ready.is_set() and not closed.is_set():
                await ws.send_json({"type": "status", "status": s.status})
                await asyncio.sleep(0.2)
            await ws.send_json({"type": "meta", "meta": s.meta, "names": s.steering.names})
            cursor = 0
            while not closed.is_set():
                done = s.done.is_set()
                n = len(s.samples)
                if n > cursor:
                    chunk = decimate(s.samples[cursor:n])
                    cursor = n
                    await ws.send_json({"type": "data", "t": [c[0] for c in chunk],
                                        "v": [c[1] for c in chunk], "status": s.status,
                                        "overrides": s.steering.log[-20:]})
                if done and cursor >= len(s.samples):
                    await ws.send_json({"type": "done", "run": s.describe()})
                    break
                await asyncio.sleep(SEND_EVERY_S)
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            task.cancel()
            s.clients -= 1
            if s.clients == 0 and not s.done.is_set() and s.choice.on_close == "stop":
                s.steering.stop()  # the page that ran it left: as it chose, the run ends
            try:
                await ws.close()
            except RuntimeError:
                pass


def make_app(out, controllers: Sequence = (), native: bool = True, token: Optional[str] = None,
             workers: Optional[int] = None) -> Starlette:
    wb = Workbench(Path(out), controllers, native, workers)
    routes = [
        Route("/", wb.index),
        Route("/api/options", wb.options),
        Route("/api/parameters", wb.parameters),
        Route("/api/runs", wb.list_runs),
        Route("/api/runs", wb.start, methods=["POST"]),
        Route("/api/upload", wb.upload, methods=["POST"]),
        Route("/api/runs/{id}", wb.describe),
        Route("/api/runs/{id}/series", wb.series),
        Route("/api/runs/{id}/override", wb.override, methods=["POST"]),
        Route("/api/runs/{id}/{action}", wb.control, methods=["POST"]),
        WebSocketRoute("/api/runs/{id}/stream", wb.stream),
        Route("/runs/{id}/{name}", wb.run_file),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    import contextlib

    @contextlib.asynccontextmanager
    async def lifespan(app):
        yield
        await asyncio.to_thread(wb.runs.shutdown)  # stop the runs, leave no thread behind

    app = Starlette(routes=routes, middleware=[Middleware(TokenGate, token=token)],
                    lifespan=lifespan)
    app.state.workbench = wb
    return app


def serve(host: str = "127.0.0.1", port: int = 8765, controllers: Sequence = (),
          out="results/serve", native: bool = True, stream=None, token: Optional[str] = None,
          workers: Optional[int] = None) -> int:
    """Run the workbench until Ctrl-C; print its URL (with the token when bound to an
    address other than loopback). Return the exit status."""
    import uvicorn
    stream = stream or sys.stdout
    for d in controllers:
        if not Path(d).is_dir():
            raise api.ScenarioError(f"--controllers {d}: not a folder")
    if workers is not None and workers < 1:
        raise api.ScenarioError(f"--workers {workers}: expected 1 or more")
    api.check_out_dir(out)
    if token is None and not is_loopback(host):
        token = secrets.token_urlsafe(18)
    app = make_app(out, controllers, native, token, workers)
    config = uvicorn.Config(app, host=host, port=port, log_level="warning", lifespan="on",
                            ws="websockets-sansio")
    server = uvicorn.Server(config)

    async def main():
        task = asyncio.create_task(server.serve())
        while not server.started:
            if task.done():
                return task.result()
            await asyncio.sleep(0.05)
        real_port = server.servers[0].sockets[0].getsockname()[1] if server.servers else port
        shown = f"[{host}]" if ":" in host else host
        url = f"http://{shown}:{real_port}/" + (f"?token={token}" if token else "")
        print(f"cosim serve: the workbench is at {url}", file=stream, flush=True)
        await task
    asyncio.run(main())
    return 0
