"""The daemon's HTTP API and web page: a FastAPI application over the daemon's hub and database.

:func:`make_app` builds it; :mod:`navigation.api.server` serves it with uvicorn on its own
thread. Requests never reach the control loop: they read the hub's snapshots, write the queue's
database (each worker thread with its own connection), and press the hub's buttons.

Authentication: the operator's token (its file, written at the daemon's first start) or a staff
token (``mailbot token create``, kept hashed in the database), sent as ``Authorization: Bearer
TOKEN`` or in the session cookie that visiting ``/?token=TOKEN`` sets (HttpOnly,
SameSite=Strict). Roles: ``operator`` may do everything; ``staff`` may request deliveries, see
the queue, cancel a delivery it requested, and press STOP. Errors are JSON ``{"error",
"detail"}`` with their status. Every response carries a strict Content-Security-Policy.
"""

import asyncio
import contextlib
import html
import json
import logging
import math
import ssl
import threading
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import cv2
import numpy as np
from fastapi import Depends, FastAPI, HTTPException, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import (
    HTMLResponse,
    JSONResponse,
    RedirectResponse,
    Response,
    StreamingResponse,
)
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, Field

from navigation.daemon.hub import Hub
from navigation.daemon.queue import STATES, Queue
from navigation.daemon.tokens import TokenStore, verify_operator
from navigation.errors import QueueError, UsageError
from navigation.world import World

__all__ = ["COOKIE", "CSP", "Tls", "check_listen", "check_tls", "exposure_warning", "make_app"]

log = logging.getLogger(__name__)

COOKIE = "mailbot_session"
CSP = (
    "default-src 'self'; img-src 'self' data:; connect-src 'self'; script-src 'self'; "
    "style-src 'self'; frame-ancestors 'none'"
)
_SECURITY = [
    (b"content-security-policy", CSP.encode()),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
]
_STATIC = resources.files("navigation.api") / "static"
_ROBOT_EVERY_S = 0.5  # the robot's state on the event stream: 2 Hz
_TEXT_MAX = 200


@dataclass(frozen=True)
class Who:
    """Who sent a request: the role and a name for the records."""

    role: str
    name: str


class DeliveryRequest(BaseModel):
    """A delivery asked for: the recipient (as the directory writes the name; case and accents
    free), and optionally who sends it, a note, and an idempotency key."""

    recipient: str = Field(min_length=1, max_length=_TEXT_MAX)
    sender: str = Field("", max_length=_TEXT_MAX)
    note: str = Field("", max_length=1000)
    key: str | None = Field(None, min_length=1, max_length=_TEXT_MAX)


def _error(status: int, error: str, detail: Any = None) -> HTTPException:
    return HTTPException(status, {"error": error, "detail": detail})


class _Databases:
    """One queue and token store per worker thread (a SQLite connection stays in its thread)."""

    def __init__(self, db: Path, world: World) -> None:
        self.db = db
        self.world = world
        self._local = threading.local()

    def queue(self) -> Queue:
        queue = getattr(self._local, "queue", None)
        if queue is None:
            queue = self._local.queue = Queue.open(self.db, self.world.people)
        return queue

    def tokens(self) -> TokenStore:
        store = getattr(self._local, "tokens", None)
        if store is None:
            store = self._local.tokens = TokenStore.open(self.db)
        return store


def make_app(
    hub: Hub,
    db: Path,
    world: World,
    operator_token: str,
    camera: Callable[[], np.ndarray | None],
    secure: bool = False,
) -> FastAPI:
    """The API and the page.

    Args:
        hub: the daemon's hub (its state, events and buttons).
        db: the queue's database (deliveries, events, tokens).
        world: the map (the directory, the map picture).
        operator_token: the operator's secret.
        camera: the newest camera frame (BGR), or None when there is none.
        secure: served over HTTPS: the session cookie is sent only over HTTPS.
    """
    app = FastAPI(
        title="mailbot",
        description="The mail robot's daemon: deliveries, the robot's state, its camera.",
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    dbs = _Databases(db, world)

    def identify(request: Request) -> Who:
        """Who sent ``request`` (its bearer token, or its session cookie).

        Raises:
            HTTPException: 401, no token or one unknown or revoked.
        """
        header = request.headers.get("authorization", "")
        secret = header[7:].strip() if header.lower().startswith("bearer ") else ""
        secret = secret or request.cookies.get(COOKIE, "")
        if not secret:
            raise _error(401, "no token", "send Authorization: Bearer TOKEN, or log in")
        if verify_operator(secret, operator_token):
            return Who("operator", "operator")
        token = dbs.tokens().check(secret)
        if token is None:
            raise _error(401, "unknown or revoked token", None)
        return Who(token.role, token.name or f"token #{token.id}")

    # on the event loop, not a worker thread: the tokens are checked in memory
    # (TokenStore.check), and a thread's hop would cost more than the check
    async def who(request: Request) -> Who:
        return identify(request)

    async def operator(user: Annotated[Who, Depends(who)]) -> Who:
        if user.role != "operator":
            raise _error(403, "operators only", {"role": user.role})
        return user

    Anyone = Annotated[Who, Depends(who)]
    Operator = Annotated[Who, Depends(operator)]

    app.add_middleware(_Headers)

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, err: HTTPException) -> JSONResponse:
        body = (
            err.detail
            if isinstance(err.detail, dict)
            else {"error": str(err.detail), "detail": None}
        )
        return JSONResponse(body, status_code=err.status_code, headers=err.headers)

    @app.exception_handler(RequestValidationError)
    async def bad_body(request: Request, err: RequestValidationError) -> JSONResponse:
        detail = [{"where": list(e["loc"]), "problem": e["msg"]} for e in err.errors()]
        return JSONResponse({"error": "bad request", "detail": detail}, status_code=422)

    # --- the page ------------------------------------------------------------------------------

    @app.get("/", include_in_schema=False)
    def page(request: Request, token: str | None = None) -> Response:
        if token is not None:  # the login URL: the token into a cookie, out of the address
            try:
                identify(_with_token(request, token))
            except HTTPException as err:
                return JSONResponse(err.detail, status_code=err.status_code)
            response = RedirectResponse("/", status_code=303)
            response.set_cookie(
                COOKIE, token, httponly=True, samesite="strict", path="/", secure=secure
            )
            return response
        text = (_STATIC / "index.html").read_text(encoding="utf-8")
        lang = _language(request.headers.get("accept-language", ""))
        return HTMLResponse(text.replace('<html lang="en">', f'<html lang="{lang}">', 1))

    app.mount("/static", StaticFiles(directory=str(_STATIC)), name="static")

    # the robot's state is read on the event loop (the hub's snapshot: an assignment read
    # under a lock, never a wait), answered as JSON without a response model's validation
    @app.get("/api/health", include_in_schema=False)
    async def health() -> JSONResponse:
        snap = hub.snapshot()
        ok = snap.get("link", {}).get("link_up", False) and snap["state"] != "stopped"
        return JSONResponse({"status": "ok" if ok else "degraded"})

    @app.get("/api/me")
    def me(user: Anyone) -> dict:
        return {"role": user.role, "name": user.name}

    # --- the robot ------------------------------------------------------------------------------

    @app.get("/api/robot", response_class=JSONResponse)
    async def robot(user: Anyone) -> JSONResponse:
        return JSONResponse(hub.snapshot())

    @app.post("/api/robot/stop")
    def stop(user: Anyone) -> dict:
        hub.press_stop(f"{user.name} ({user.role})")
        return {"estop": True}

    @app.post("/api/robot/resume")
    def resume(user: Operator) -> dict:
        hub.resume(user.name)
        return {"estop": False}

    @app.post("/api/robot/homed")
    def homed(user: Operator) -> dict:
        dbs.queue().homed(f"confirmed at home by {user.name} on the page")
        return {"needs_homing": False}

    @app.get("/api/directory")
    def directory(user: Anyone) -> list[dict]:
        doors = {d.room: d.id for d in world.doors if d.room}
        return [
            {"name": p.name, "title": p.title, "room": p.room, "door": doors.get(p.room)}
            for p in world.people
        ]

    # --- deliveries -----------------------------------------------------------------------------

    @app.post("/api/deliveries", status_code=201)
    def add(body: DeliveryRequest, user: Anyone) -> dict:
        queue = dbs.queue()
        try:
            job = queue.add(
                body.recipient,
                sender=body.sender,
                note=body.note,
                key=body.key,
                requested_by=f"{user.role}:{user.name}",
            )
        except QueueError as err:
            raise _error(422, str(err), {"closest": queue.closest(body.recipient)}) from err
        hub.publish("job", job.as_dict())
        return job.as_dict()

    @app.get("/api/deliveries")
    def deliveries(
        user: Anyone,
        state: Annotated[str | None, Query(pattern="^(" + "|".join(STATES) + ")$")] = None,
    ) -> list[dict]:
        return [job.as_dict() for job in dbs.queue().deliveries(state)]

    @app.get("/api/deliveries/{job}")
    def delivery(job: int, user: Anyone) -> dict:
        queue = dbs.queue()
        try:
            found = queue.get(job)
        except QueueError as err:
            raise _error(404, str(err)) from err
        events = [{"at": e.at, "state": e.state, "cause": e.cause} for e in queue.events(job)]
        return {**found.as_dict(), "events": events}

    @app.post("/api/deliveries/{job}/cancel")
    def cancel(job: int, user: Anyone) -> dict:
        queue = dbs.queue()
        try:
            found = queue.get(job)
        except QueueError as err:
            raise _error(404, str(err)) from err
        if user.role != "operator" and found.requested_by != f"{user.role}:{user.name}":
            raise _error(403, "staff may cancel only the deliveries they requested", {"id": job})
        try:
            cancelled = queue.cancel(found.id)
        except QueueError as err:
            raise _error(409, str(err), {"state": found.state}) from err
        hub.publish("job", cancelled.as_dict())
        return cancelled.as_dict()

    # --- live -----------------------------------------------------------------------------------

    @app.get("/api/events")
    async def events(request: Request, user: Anyone) -> StreamingResponse:
        return StreamingResponse(_stream(hub), media_type="text/event-stream")

    @app.get("/api/camera.jpg")
    def camera_jpg(user: Anyone) -> Response:
        frame = camera()
        if frame is None:
            raise _error(503, "no camera frame yet")
        _, data = cv2.imencode(".jpg", _annotated(frame, hub), [cv2.IMWRITE_JPEG_QUALITY, 80])
        return Response(
            data.tobytes(), media_type="image/jpeg", headers={"Cache-Control": "no-store"}
        )

    @app.get("/api/map.svg")
    def map_svg(user: Anyone) -> Response:
        svg = map_picture(world, hub.snapshot().get("estimate"))
        return Response(svg, media_type="image/svg+xml", headers={"Cache-Control": "no-store"})

    # --- the API's own description, for operators ---------------------------------------------

    @app.get("/openapi.json", include_in_schema=False)
    def openapi(user: Operator) -> dict:
        return app.openapi()

    @app.get("/docs", include_in_schema=False)
    def docs(user: Operator) -> HTMLResponse:
        return HTMLResponse(_docs_page(app.openapi()))

    return app


class _Headers:
    """The security headers on every HTTP response: a plain ASGI middleware (Starlette's
    ``BaseHTTPMiddleware`` costs a task and two memory streams a request)."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def send_with_headers(message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", ()), *_SECURITY]}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def _with_token(request: Request, token: str) -> Request:
    """The request as if it carried ``token`` as its bearer (to check a login URL's)."""
    scope = dict(request.scope)
    scope["headers"] = [(b"authorization", f"Bearer {token}".encode())]
    return Request(scope)


def _language(accept: str) -> str:
    """ "es" when the browser prefers Spanish to English, else "en"."""
    best: dict[str, float] = {}
    for part in accept.split(","):
        tag, _, params = part.strip().partition(";")
        q = 1.0
        if params.strip().startswith("q="):
            try:
                q = float(params.strip()[2:])
            except ValueError:
                q = 0.0
        lang = tag.strip().lower()[:2]
        best[lang] = max(best.get(lang, 0.0), q)
    return "es" if best.get("es", 0.0) > best.get("en", 0.0) else "en"


async def _stream(hub: Hub):
    """Server-Sent Events: the hub's events as they come, and the robot at 2 Hz. The stream
    sleeps until an event or the next robot's time (the publisher wakes it); Starlette ends
    it when the client goes."""
    loop = asyncio.get_running_loop()
    ready = asyncio.Event()
    events = hub.subscribe(lambda: loop.call_soon_threadsafe(ready.set))
    try:
        yield "retry: 2000\n\n"
        next_robot = 0.0
        while True:
            now = loop.time()
            if now >= next_robot:
                next_robot = now + _ROBOT_EVERY_S
                yield _sse("robot", hub.snapshot())
            ready.clear()
            while not events.empty():
                kind, data = events.get_nowait()
                yield _sse(kind, data)
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(max(0.0, next_robot - loop.time())):
                    await ready.wait()
    finally:
        hub.unsubscribe(events)


def _sse(kind: str, data: Any) -> str:
    return f"event: {kind}\ndata: {json.dumps(data, ensure_ascii=False)}\n\n"


def _annotated(frame: np.ndarray, hub: Hub) -> np.ndarray:
    """The frame with what perception last found drawn on it (door edges, the plate)."""
    image = frame if frame.ndim == 3 else cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    image = image.copy()
    seen = hub.seen()
    for x0, y0, x1, y1 in seen.get("segments", ()):
        cv2.line(image, (int(x0), int(y0)), (int(x1), int(y1)), (0, 200, 255), 2)
    corners = seen.get("plate")
    if corners:
        cv2.polylines(image, [np.array(corners, np.int32)], True, (0, 255, 0), 2)
    return image


def map_picture(world: World, estimate: dict | None) -> str:
    """The corridor from above as SVG: walls, doors (with their ids), home, and the robot."""
    scale = 100.0  # px per metre
    pad = 30.0
    L, W = world.length_m, world.width_m
    width, height = L * scale + 2 * pad, W * scale + 2 * pad

    def xy(x: float, y: float) -> tuple[float, float]:  # map (y left) to SVG (y down)
        return pad + x * scale, pad + (W / 2 - y) * scale

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width:.0f} {height:.0f}" '
        f'width="{width:.0f}" height="{height:.0f}">',
        f'<rect x="{pad}" y="{pad}" width="{L * scale:.0f}" height="{W * scale:.0f}" '
        'fill="#f4f1ea" stroke="#555" stroke-width="4"/>',
    ]
    for door in world.doors:
        if door.wall in ("left", "right"):
            y = world.wall_y(door.wall)
            (x0, y0), (x1, y1) = (
                xy(door.center_m - door.width_m / 2, y),
                xy(door.center_m + door.width_m / 2, y),
            )
        else:
            (x0, y0), (x1, y1) = (
                xy(L, door.center_m - door.width_m / 2),
                xy(L, door.center_m + door.width_m / 2),
            )
        parts.append(
            f'<line x1="{x0:.1f}" y1="{y0:.1f}" x2="{x1:.1f}" y2="{y1:.1f}" '
            'stroke="#8b5a2b" stroke-width="10"/>'
        )
        tx, ty = (x0 + x1) / 2, (y0 + y1) / 2 + (-14 if door.wall == "left" else 24)
        parts.append(
            f'<text x="{tx:.1f}" y="{ty:.1f}" font-size="14" text-anchor="middle">'
            f"{html.escape(door.id)}</text>"
        )
    hx, hy = xy(world.home[0], world.home[1])
    parts.append(f'<rect x="{hx - 6:.1f}" y="{hy - 6:.1f}" width="12" height="12" fill="#7b3fa0"/>')
    if estimate is not None:
        rx, ry = xy(estimate["x_m"], estimate["y_m"])
        yaw = math.radians(estimate["yaw_deg"])
        tip = (rx + 22 * math.cos(yaw), ry - 22 * math.sin(yaw))
        parts.append(f'<circle cx="{rx:.1f}" cy="{ry:.1f}" r="12" fill="#1f77b4" class="robot"/>')
        parts.append(
            f'<line x1="{rx:.1f}" y1="{ry:.1f}" x2="{tip[0]:.1f}" y2="{tip[1]:.1f}" '
            'stroke="#fff" stroke-width="4"/>'
        )
    parts.append("</svg>")
    return "\n".join(parts)


def _docs_page(schema: dict) -> str:
    """The API's endpoints as a plain page (no script: the robot may have no internet for a
    documentation viewer's files)."""
    rows = []
    for path, methods in sorted(schema.get("paths", {}).items()):
        for method, op in methods.items():
            summary = html.escape(op.get("summary", ""))
            rows.append(
                f"<tr><td>{method.upper()}</td><td><code>{html.escape(path)}</code></td><td>{summary}</td></tr>"
            )
    return (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        "<title>mailbot API</title></head>"
        '<body><h1>mailbot API</h1><p>The schema: <a href="/openapi.json">/openapi.json</a>.</p>'
        "<table>" + "".join(rows) + "</table></body></html>"
    )


@dataclass(frozen=True)
class Tls:
    """The daemon's own HTTPS: a certificate and its key, both PEM files."""

    cert: Path
    key: Path


def check_tls(cert: Path | None, key: Path | None) -> Tls | None:
    """``--tls-cert`` and ``--tls-key``, loaded once to see that they are a pair (None: plain
    HTTP).

    Raises:
        UsageError: one given without the other, a file missing or unreadable, or not a PEM
            certificate and the key that goes with it.
    """
    if cert is None and key is None:
        return None
    if cert is None or key is None:
        given, missing = ("--tls-cert", "--tls-key") if key is None else ("--tls-key", "--tls-cert")
        raise UsageError(f"{given} without {missing}: give the certificate and its key together")
    for flag, path in (("--tls-cert", cert), ("--tls-key", key)):
        if not path.is_file():
            raise UsageError(f"{flag} {path}: no such file; give a PEM file")
    try:
        ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(cert, key)
    except (ssl.SSLError, OSError, ValueError) as err:
        raise UsageError(
            f"--tls-cert {cert} --tls-key {key}: not a PEM certificate and its private key "
            f"({getattr(err, 'reason', None) or err}); give the pair the certificate was made with"
        ) from err
    return Tls(cert, key)


def exposure_warning(listen: str, host: str, tls: bool) -> str | None:
    """What to warn of when the API listens beyond this machine without HTTPS (tokens and
    cookies would cross the network readable), or None."""
    if tls or host in ("127.0.0.1", "::1", "localhost"):
        return None
    return (
        f"--listen {listen}: the API is open to the network over plain HTTP; put a TLS "
        "terminator (a reverse proxy with HTTPS) in front of it, or give --tls-cert and "
        "--tls-key"
    )


def check_listen(text: str) -> tuple[str, int]:
    """``HOST:PORT`` of ``--listen``.

    Raises:
        UsageError: not HOST:PORT with a port 0-65535.
    """
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise UsageError(f"--listen {text!r}: give HOST:PORT, e.g. 127.0.0.1:8080")
    return host.strip("[]"), int(port)
