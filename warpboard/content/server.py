"""The content server's HTTP API (standard library ``http.server``, one thread per request).

=========================================  =====================================================
``POST /pages``  ``{"url", "width", "height"}``  open a page; 201 and its info (``id``, size, version)
``GET /pages``                                  ``{"pages": [info, ...]}``
``GET /pages/ID``                               one page's info
``DELETE /pages/ID``                            close it; 204
``GET /pages/ID/bitmap[?since=N]``              its latest capture, ``image/png``, header
                                                ``X-Version``; 304 when the version is not above N
``POST /pages/ID/events``                       ``{"type": "click", "u", "v"}`` or
                                                ``{"type": "scroll", "u", "v", "dy"}``; 200 and info
``GET /health``                                 ``{"ok": true, "pages": n}``
=========================================  =====================================================

Errors come back as JSON ``{"error": message, "kind": ...}``: 400 ``bad_request`` or ``refused``,
404 ``unknown``, 502 ``unreachable``, 503 ``limit``, 504 ``timeout``.
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

from .browser import (ContentError, PageHost, PageLimit, PageLoadFailed, PageLoadTimeout, UnknownPage)
from .policy import HostUnreachable, URLRefused

MAX_BODY = 64 * 1024


def error_kind(exc: BaseException) -> tuple[int, str]:
    """(HTTP status, kind) of an exception raised by the page host."""
    if isinstance(exc, URLRefused):
        return 400, "refused"
    if isinstance(exc, UnknownPage):
        return 404, "unknown"
    if isinstance(exc, PageLimit):
        return 503, "limit"
    if isinstance(exc, (PageLoadTimeout, TimeoutError)):
        return 504, "timeout"
    if isinstance(exc, (PageLoadFailed, HostUnreachable, ConnectionError)):
        return 502, "unreachable"
    if isinstance(exc, (ValueError, TypeError)):
        return 400, "bad_request"
    return 500, "error"


class _Handler(BaseHTTPRequestHandler):
    server_version = "warpboard-content/1"
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt, *args):  # quiet by default; the CLI turns logging on
        if self.server.verbose:
            super().log_message(fmt, *args)

    # ---------------------------------------------------------------- replies
    def _send(self, status: int, body: bytes = b"", ctype: str = "application/json", headers=()):
        self.send_response(status)
        if status != 204 and status != 304:
            self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        for k, v in headers:
            self.send_header(k, v)
        self.end_headers()
        if body and self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj) -> None:
        self._send(status, json.dumps(obj).encode())

    def _fail(self, exc: BaseException) -> None:
        status, kind = error_kind(exc)
        self._json(status, {"error": str(exc), "kind": kind})

    def _body(self) -> dict:
        try:
            n = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            raise ValueError("Content-Length must be an integer") from None
        if n > MAX_BODY:
            raise ValueError(f"request body of {n} bytes is over the {MAX_BODY} byte limit")
        raw = self.rfile.read(n) if n else b"{}"
        try:
            obj = json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"request body is not JSON: {exc}") from None
        if not isinstance(obj, dict):
            raise ValueError(f"request body must be a JSON object, got {type(obj).__name__}")
        return obj

    def _route(self):
        parts = urlsplit(self.path)
        segs = [s for s in parts.path.split("/") if s]
        return segs, parse_qs(parts.query)

    # ---------------------------------------------------------------- verbs
    def do_GET(self):
        host: PageHost = self.server.host
        segs, query = self._route()
        try:
            if segs == ["health"]:
                return self._json(200, {"ok": True, "pages": len(host.pages())})
            if segs == ["pages"]:
                return self._json(200, {"pages": [p.as_dict() for p in host.pages()]})
            if len(segs) == 2 and segs[0] == "pages":
                return self._json(200, host.info(segs[1]).as_dict())
            if len(segs) == 3 and segs[0] == "pages" and segs[2] == "bitmap":
                since = query.get("since", ["0"])[0]
                try:
                    since = int(since)
                except ValueError:
                    raise ValueError(f"since must be an integer, got {since!r}") from None
                version, png = host.bitmap(segs[1])
                if version <= since:
                    return self._send(304, headers=[("X-Version", str(version))])
                return self._send(200, png, "image/png", [("X-Version", str(version)), ("Cache-Control", "no-store")])
            self._json(404, {"error": f"no such endpoint: GET {self.path}", "kind": "unknown"})
        except Exception as exc:
            self._fail(exc)

    def do_POST(self):
        host: PageHost = self.server.host
        segs, _ = self._route()
        try:
            body = self._body()
            if segs == ["pages"]:
                url = body.get("url")
                info = host.open(url, body.get("width", 1024), body.get("height", 768))
                return self._json(201, info.as_dict())
            if len(segs) == 3 and segs[0] == "pages" and segs[2] == "events":
                kind = body.get("type")
                if kind == "click":
                    host.click(segs[1], body.get("u"), body.get("v"))
                elif kind == "scroll":
                    host.scroll(segs[1], body.get("u", 0.5), body.get("v", 0.5), body.get("dy", 0))
                else:
                    raise ValueError(f"event type must be 'click' or 'scroll', got {kind!r}")
                return self._json(200, host.info(segs[1]).as_dict())
            self._json(404, {"error": f"no such endpoint: POST {self.path}", "kind": "unknown"})
        except Exception as exc:
            self._fail(exc)

    def do_DELETE(self):
        segs, _ = self._route()
        try:
            if len(segs) == 2 and segs[0] == "pages":
                self.server.host.close_page(segs[1])
                return self._send(204)
            self._json(404, {"error": f"no such endpoint: DELETE {self.path}", "kind": "unknown"})
        except Exception as exc:
            self._fail(exc)


class ContentServer:
    """The HTTP API over a :class:`PageHost`, served on a background thread.

    ``ContentServer(host, port=0)`` binds 127.0.0.1 (port 0: any free port; see :attr:`url`).
    Use it as a context manager, or call :meth:`close`. The host is closed with it when
    ``own_host`` is true (the default)."""

    def __init__(self, host: PageHost, *, bind: str = "127.0.0.1", port: int = 0, own_host: bool = True,
                 verbose: bool = False):
        if not isinstance(host, PageHost):
            raise TypeError(f"host must be a PageHost, got {type(host).__name__}")
        self.host = host
        self.own_host = own_host
        self._http = ThreadingHTTPServer((bind, port), _Handler)
        self._http.daemon_threads = True
        self._http.host = host
        self._http.verbose = verbose
        self._thread = threading.Thread(target=self._http.serve_forever, name="warpboard-content", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """Base URL of the API, e.g. ``http://127.0.0.1:8765``."""
        host, port = self._http.server_address[:2]
        return f"http://{host}:{port}"

    def close(self) -> None:
        self._http.shutdown()
        self._http.server_close()
        if self.own_host:
            self.host.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def main(argv=None) -> None:
    """``python -m warpboard.content``: serve pages until interrupted."""
    import argparse

    from .policy import UrlPolicy

    ap = argparse.ArgumentParser(prog="python -m warpboard.content", description=__doc__.split("\n")[0])
    ap.add_argument("--bind", default="127.0.0.1", help="address to serve the API on (default 127.0.0.1)")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--allow", action="append", default=[],
                    help="a non-public network pages may use, e.g. 127.0.0.1 or 10.0.0.0/8 (repeatable)")
    ap.add_argument("--chromium", default=None, help="Chromium executable (default: found on the PATH)")
    ap.add_argument("--max-pages", type=int, default=32)
    ap.add_argument("--max-texture", type=int, default=2048)
    ap.add_argument("--load-timeout", type=float, default=15.0)
    ap.add_argument("--refresh", type=float, default=0.5, help="seconds between captures of each page")
    ap.add_argument("--capture-timeout", type=float, default=5.0,
                    help="seconds a capture may take before the page counts as unresponsive")
    ap.add_argument("--quiet", action="store_true", help="do not log requests")
    args = ap.parse_args(argv)
    host = PageHost(UrlPolicy(allow=tuple(args.allow)), executable=args.chromium, load_timeout=args.load_timeout,
                    max_pages=args.max_pages, max_texture=args.max_texture, refresh=args.refresh,
                    capture_timeout=args.capture_timeout)
    server = ContentServer(host, bind=args.bind, port=args.port, verbose=not args.quiet)
    print(f"warpboard content server on {server.url} (Chromium {host.executable}); Ctrl-C stops it", flush=True)
    import signal

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()


__all__ = ["ContentError", "ContentServer", "error_kind", "main"]
