"""Local HTTP server for a :class:`~doduo.viewer.session.ViewerSession` (stdlib ``http.server``).

Routes (everything else is 404; nothing is read from disk after start-up):

* ``GET /`` — the page; ``GET /static/viewer.js``, ``/static/viewer.css`` — its code.
* ``GET /image/src.png``, ``/image/dst.png``, ``/layer/{flow,warped,fb,confidence}.png`` — the pair and overlays.
* ``GET /api/meta`` — sizes, grid, stride, model, asset URLs (JSON).
* ``GET /api/point?x=X&y=Y`` — one source point: target, confidence, forward-backward error,
  grid cell, its candidate cells and their probabilities (JSON).
* ``POST /api/match`` with ``{"points": [[x, y], ...]}`` — many points (JSON).

Bad requests get a JSON ``{"error": ...}`` with 400 (bad parameters or JSON), 404, 405, 411,
413 (body over ``MAX_BODY`` bytes) or 415 (not JSON).
"""
from __future__ import annotations

import json
import math
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Callable, Optional
from urllib.parse import parse_qs, urlsplit

from .page import page_assets
from .session import ASSETS, ViewerSession

MAX_BODY = 1 << 20  # bytes accepted in a POST body
LISTEN_BACKLOG = 128  # pending connections the kernel queues while every worker is busy (socketserver's default: 5)
CONNECTION_TIMEOUT = 30.0  # seconds a connection may sit idle (or send slowly) before it is closed
LOOPBACK = ("127.0.0.1", "localhost", "::1")
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; "
       "base-uri 'none'; form-action 'none'; frame-ancestors 'none'")


class RequestError(Exception):
    """An HTTP error answer: status and one-line message."""

    def __init__(self, status: HTTPStatus, message: str, allow: Optional[str] = None):
        super().__init__(message)
        self.status = status
        self.allow = allow  # the Allow header of a 405


class ViewerApp:
    """Routing and answers, independent of the socket layer.

    Args:
        session: the inspected pair.
        allowed_hosts: accepted ``Host`` header names (guards against DNS rebinding); None = any.
    """

    def __init__(self, session: ViewerSession, allowed_hosts: Optional[set[str]] = None):
        self.session = session
        self.allowed_hosts = allowed_hosts
        self.files: dict[str, tuple[str, bytes]] = dict(page_assets())  # path -> (content type, bytes)
        for name, (fmt, data) in session.encoded_assets("png").items():
            self.files["/" + ASSETS[name][0]] = (f"image/{fmt}", data)
        self.meta = json.dumps(session.meta({k: v[0] for k, v in ASSETS.items()})).encode()

    def check_host(self, host: Optional[str]) -> None:
        """Raise a 400 unless the ``Host`` header names an allowed host (any port)."""
        if self.allowed_hosts is None:
            return
        host = host or ""
        name = host.split("]")[0][1:] if host.startswith("[") else host.rsplit(":", 1)[0]  # "[::1]:80" / "a:80"
        if name not in self.allowed_hosts:
            raise RequestError(HTTPStatus.BAD_REQUEST, f"unexpected Host header {host!r}; open the address the server printed")

    def allowed(self, path: str) -> Optional[str]:
        """The methods a path accepts (an Allow header), or None for an unknown path."""
        if path == "/api/match":
            return "POST"
        if path in self.files or path in ("/", "/api/meta", "/api/point"):
            return "GET, HEAD"
        return None

    def refuse(self, method: str, path: str) -> None:
        """Raise the 405 (known path) or 404 for a method the path does not accept."""
        allow = self.allowed(path)
        if allow is None:
            raise RequestError(HTTPStatus.NOT_FOUND, f"no such resource: {path}")
        raise RequestError(HTTPStatus.METHOD_NOT_ALLOWED, f"{method} is not accepted for {path}; use {allow}", allow)

    def get(self, target: str) -> tuple[HTTPStatus, str, bytes]:
        url = urlsplit(target)
        path = url.path
        if path in ("/", "/index.html"):
            path = "/index.html"
        if path in self.files:
            ctype, body = self.files[path]
            return HTTPStatus.OK, ctype, body
        if path == "/api/meta":
            return HTTPStatus.OK, "application/json", self.meta
        if path == "/api/match":
            self.refuse("GET", path)
        if path == "/api/point":
            x, y = _xy(parse_qs(url.query, keep_blank_values=True))
            try:
                return _json(self.session.query.point_json(x, y))
            except ValueError as exc:
                raise RequestError(HTTPStatus.BAD_REQUEST, str(exc)) from None
        raise RequestError(HTTPStatus.NOT_FOUND, f"no such resource: {path}")

    def post(self, target: str, body: bytes) -> tuple[HTTPStatus, str, bytes]:
        path = urlsplit(target).path
        if path != "/api/match":
            self.refuse("POST", path)
        try:
            req = json.loads(body.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise RequestError(HTTPStatus.BAD_REQUEST, f"malformed JSON body: {exc}") from None
        if not isinstance(req, dict) or not isinstance(req.get("points"), list):
            raise RequestError(HTTPStatus.BAD_REQUEST, 'body must be a JSON object {"points": [[x, y], ...]}')
        pts = req["points"]
        if not all(isinstance(p, list) and len(p) == 2 and all(_is_num(v) for v in p) for p in pts):
            raise RequestError(HTTPStatus.BAD_REQUEST, "each point must be a list [x, y] of two numbers")
        if not pts:
            raise RequestError(HTTPStatus.BAD_REQUEST, "points is empty; give at least one [x, y]")
        try:
            a = self.session.query.answer(pts)
        except ValueError as exc:
            raise RequestError(HTTPStatus.BAD_REQUEST, str(exc)) from None
        return _json({"points": a.target.tolist(), "confidence": a.confidence.tolist(), "fb_error": a.fb_error.tolist()})


def _json(obj) -> tuple[HTTPStatus, str, bytes]:
    return HTTPStatus.OK, "application/json", json.dumps(obj).encode()


def _is_num(v) -> bool:
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond float range
        return False


def _xy(qs: dict[str, list[str]]) -> tuple[float, float]:
    out = []
    for key in ("x", "y"):
        vals = qs.get(key)
        if not vals or len(vals) != 1:
            raise RequestError(HTTPStatus.BAD_REQUEST, f"give exactly one query parameter {key}=<number>")
        try:
            v = float(vals[0])
        except ValueError:
            raise RequestError(HTTPStatus.BAD_REQUEST, f"{key}={vals[0]!r} is not a number") from None
        if not math.isfinite(v):
            raise RequestError(HTTPStatus.BAD_REQUEST, f"{key} must be finite")
        out.append(v)
    return out[0], out[1]


def _handler(app: ViewerApp, log: Optional[Callable[[str], None]]) -> type:
    class Handler(BaseHTTPRequestHandler):
        server_version = "doduo-viewer"
        protocol_version = "HTTP/1.1"
        timeout = CONNECTION_TIMEOUT  # idle keep-alive connections end, their threads with them
        disable_nagle_algorithm = True  # headers and body go out at once (no 40 ms delayed-ACK stalls)

        def log_message(self, fmt: str, *args) -> None:
            if log is not None:
                log(fmt % args)

        def _send(self, status: HTTPStatus, ctype: str, body: bytes, head: bool = False, extra: Optional[dict] = None) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype + ("; charset=utf-8" if ctype.startswith(("text/", "application/")) else ""))
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Content-Security-Policy", CSP)
            for k, v in (extra or {}).items():
                self.send_header(k, v)
            self.end_headers()
            if not head:
                self.wfile.write(body)

        def _error(self, err: RequestError, head: bool = False) -> None:
            body = json.dumps({"error": str(err), "status": int(err.status)}).encode()
            self._send(err.status, "application/json", body, head, {"Allow": err.allow} if err.allow else None)

        def _get(self, head: bool) -> None:
            try:
                app.check_host(self.headers.get("Host"))
                self._send(*app.get(self.path), head=head)
            except RequestError as err:
                self._error(err, head)
            except Exception as exc:  # noqa: BLE001 - answer, do not drop the connection
                self._error(RequestError(HTTPStatus.INTERNAL_SERVER_ERROR, f"internal error: {exc}"), head)

        def do_GET(self) -> None:
            self._get(head=False)

        def do_HEAD(self) -> None:
            self._get(head=True)

        def do_POST(self) -> None:
            try:
                app.check_host(self.headers.get("Host"))
                length = self.headers.get("Content-Length")
                if length is None or not length.isdigit():
                    self.close_connection = True
                    raise RequestError(HTTPStatus.LENGTH_REQUIRED, "POST needs a Content-Length header")
                if int(length) > MAX_BODY:
                    self.close_connection = True  # the body is not read
                    raise RequestError(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, f"body of {length} bytes exceeds {MAX_BODY}")
                body = self.rfile.read(int(length))
                ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
                if ctype != "application/json":
                    raise RequestError(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "send the body as Content-Type: application/json")
                self._send(*app.post(self.path, body))
            except RequestError as err:
                self._error(err)
            except Exception as exc:  # noqa: BLE001
                self._error(RequestError(HTTPStatus.INTERNAL_SERVER_ERROR, f"internal error: {exc}"))

        def _not_allowed(self) -> None:
            try:
                app.refuse(self.command, urlsplit(self.path).path)
            except RequestError as err:
                self.close_connection = True  # a body, if any, is not read
                self._error(err)

        do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _not_allowed

    return Handler


class ViewerHTTPServer(ThreadingHTTPServer):
    """:class:`ThreadingHTTPServer` with a listen backlog for bursts of clients (one thread per connection)."""

    request_queue_size = LISTEN_BACKLOG
    daemon_threads = True


def make_server(session: ViewerSession, host: str = "127.0.0.1", port: int = 0,
                log: Optional[Callable[[str], None]] = None) -> ThreadingHTTPServer:
    """A ready (not yet serving) HTTP server; ``port=0`` picks a free port (see ``server.server_port``)."""
    if not 0 <= int(port) <= 65535:
        raise ValueError(f"port must be in 0..65535 (0 = any free port), got {port}")
    allowed = {host, *LOOPBACK} if host in LOOPBACK else None
    app = ViewerApp(session, allowed_hosts=allowed)
    return ViewerHTTPServer((host, port), _handler(app, log))


def serve_in_thread(server: ThreadingHTTPServer) -> threading.Thread:
    """Start ``server.serve_forever`` in a daemon thread (stop with ``server.shutdown()``)."""
    t = threading.Thread(target=server.serve_forever, daemon=True)
    t.start()
    return t
