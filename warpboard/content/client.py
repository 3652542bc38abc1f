"""The board side of live content: an HTTP client of the content server, and
:class:`LiveContent`, which keeps a board's fliers in step with their pages.

The simulation never waits on the network: posts, clicks and texture downloads run on
background threads, and :meth:`LiveContent.update` (called by :meth:`LiveContent.step` before
every frame) only applies what has already arrived: new fliers for finished posts, new pictures
for pages whose version went up.
"""

from __future__ import annotations

import concurrent.futures
import io
import json
import threading
import urllib.error
import urllib.request
from typing import Sequence

import numpy as np

from ..config import check_real, check_vector
from ..scene import Board, Flier, Hit
from .browser import ContentError, PageInfo, PageLimit, PageLoadFailed, PageLoadTimeout, UnknownPage
from .policy import URLRefused

_ERRORS = {"refused": URLRefused, "timeout": PageLoadTimeout, "unreachable": PageLoadFailed, "limit": PageLimit,
           "unknown": UnknownPage, "bad_request": ValueError}


class ContentClient:
    """HTTP client of a :class:`~warpboard.content.ContentServer` at ``base_url``.

    Errors the server reports are raised as the same exception types the page host raises
    (URLRefused, PageLoadTimeout, PageLoadFailed, PageLimit, UnknownPage, ValueError); a server
    that cannot be reached raises :class:`ContentError`."""

    def __init__(self, base_url: str, *, timeout: float = 30.0):
        if not isinstance(base_url, str) or not base_url.startswith(("http://", "https://")):
            raise ValueError(f"base_url must be an http(s) URL, got {base_url!r}")
        self.base_url = base_url.rstrip("/")
        self.timeout = check_real("timeout", timeout, low=0.0, low_open=True)
        self._opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))  # the server is local

    def _request(self, method: str, path: str, body=None, *, timeout=None):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base_url + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"} if data else {})
        try:
            with self._opener.open(req, timeout=timeout or self.timeout) as resp:
                return resp.status, dict(resp.headers), resp.read()
        except urllib.error.HTTPError as err:
            raw = err.read()
            if err.code == 304:
                return 304, dict(err.headers), b""
            try:
                payload = json.loads(raw)
                message, kind = payload["error"], payload.get("kind")
            except (ValueError, KeyError, TypeError):
                raise ContentError(f"{method} {path}: HTTP {err.code}") from None
            raise _ERRORS.get(kind, ContentError)(message) from None
        except (urllib.error.URLError, OSError) as err:
            reason = getattr(err, "reason", err)
            raise ContentError(f"content server {self.base_url} did not answer {method} {path}: {reason}") from None

    def _json(self, method, path, body=None, **kw):
        _, _, raw = self._request(method, path, body, **kw)
        return json.loads(raw) if raw else None

    def post(self, url: str, width: int = 1024, height: int = 768) -> PageInfo:
        """Open ``url`` as a page of ``width`` x ``height`` px; returns its info (blocks while it loads)."""
        return PageInfo(**self._json("POST", "/pages", {"url": url, "width": width, "height": height}))

    def pages(self) -> list[PageInfo]:
        return [PageInfo(**p) for p in self._json("GET", "/pages")["pages"]]

    def info(self, pid: str) -> PageInfo:
        return PageInfo(**self._json("GET", f"/pages/{pid}"))

    def remove(self, pid: str) -> None:
        self._request("DELETE", f"/pages/{pid}")

    def bitmap(self, pid: str, since: int = 0, *, timeout: float | None = None):
        """``(version, png_bytes)`` of page ``pid`` if its version is above ``since``, else None."""
        status, headers, raw = self._request("GET", f"/pages/{pid}/bitmap?since={int(since)}", timeout=timeout)
        if status == 304:
            return None
        return int(headers.get("X-Version", "0")), raw

    def click(self, pid: str, u: float, v: float) -> PageInfo:
        return PageInfo(**self._json("POST", f"/pages/{pid}/events", {"type": "click", "u": u, "v": v}))

    def scroll(self, pid: str, u: float, v: float, dy: float) -> PageInfo:
        return PageInfo(**self._json("POST", f"/pages/{pid}/events", {"type": "scroll", "u": u, "v": v, "dy": dy}))


def decode_png(data: bytes) -> np.ndarray:
    """(H, W, 3 or 4) uint8 pixels of PNG ``data``."""
    import imageio.v3 as iio

    return np.asarray(iio.imread(io.BytesIO(data), extension=".png"))


class Posting:
    """A URL posted with :meth:`LiveContent.post`: ``done()`` once the page has loaded or failed;
    ``flier`` is its flier once :meth:`LiveContent.update` has added it; ``error`` the reason it
    failed (URLRefused, PageLoadTimeout, ...), else None."""

    def __init__(self, live, url, future, place):
        self.url = url
        self.flier: Flier | None = None
        self.page: PageInfo | None = None
        self._live, self._future, self._place = live, future, place
        self._failed: BaseException | None = None  # the board refused the flier

    def done(self) -> bool:
        return self._future.done()

    @property
    def error(self) -> BaseException | None:
        if self._failed is not None:
            return self._failed
        return self._future.exception() if self._future.done() else None

    def wait(self, timeout: float | None = None) -> Flier:
        """Block until the page has loaded (then add its flier) and return the flier, or raise
        why it failed. For scripts and tests; a running board calls :meth:`LiveContent.update`."""
        self._future.result(timeout)
        self._live.update()
        if self.flier is None:
            raise self.error or ContentError(f"{self.url!r} was not added")
        return self.flier

    def __repr__(self):
        state = "pending" if not self.done() else ("failed" if self.error else "loaded")
        return f"Posting({self.url!r}, {state})"


class LiveContent:
    """Fliers whose pictures are live web pages on a content server.

    Args:
        board: the :class:`~warpboard.Board` the fliers go on.
        client: a :class:`ContentClient`.
        refresh: seconds between texture polls of every page.
        workers: background threads for posts and clicks (a page that loads slowly holds one).
    """

    def __init__(self, board: Board, client: ContentClient, *, refresh: float = 0.25, workers: int = 4):
        if not isinstance(board, Board):
            raise TypeError(f"board must be a Board, got {type(board).__name__}")
        if not isinstance(client, ContentClient):
            raise TypeError(f"client must be a ContentClient, got {type(client).__name__}")
        self.board, self.client = board, client
        self.refresh = check_real("refresh", refresh, low=0.0, low_open=True)
        workers = check_real("workers", workers, low=1, integer=True)
        self._pool = concurrent.futures.ThreadPoolExecutor(workers, thread_name_prefix="warpboard-live")
        self._lock = threading.Lock()
        self._postings: list[Posting] = []
        self._pages: dict[int, str] = {}  # flier id -> page id
        self._fliers: dict[str, Flier] = {}  # page id -> flier
        self._versions: dict[str, int] = {}  # page id -> version shown
        self._fresh: dict[str, tuple[int, np.ndarray]] = {}  # page id -> newest arrived (version, pixels)
        self.errors: list[BaseException] = []  #: failures of background clicks and polls, oldest first
        self.texture_updates = 0  #: pictures applied to fliers so far
        self._stop = threading.Event()
        self._poller = threading.Thread(target=self._poll, name="warpboard-live-poll", daemon=True)
        self._poller.start()

    # ------------------------------------------------------------------ posting
    def post(self, url: str, *, center: Sequence[float], width: float = 0.3, texture_size: Sequence[int] = (1024, 768),
             angle: float = 0.0, pins: Sequence = ()) -> Posting:
        """Post ``url``: the server opens it with ``texture_size`` (px) on a background thread; once
        loaded, :meth:`update` adds a flier of ``width`` m (its height follows the page's aspect)
        at ``center`` with the page as its picture, pinned at texture coordinates ``pins``.
        Returns at once; the URL's scheme and form are checked here (URLRefused)."""
        from .policy import UrlPolicy

        UrlPolicy().split(url)
        center = check_vector("center", center, 2)
        width = check_real("width", width, low=0.0, low_open=True)
        angle = check_real("angle", angle)
        tw, th = check_vector("texture_size", texture_size, 2, low=1)
        pins = [check_vector(f"pins[{i}]", p, 2, low=0.0, high=1.0) for i, p in enumerate(pins)]
        future = self._pool.submit(self._load, url, int(tw), int(th))
        posting = Posting(self, url, future, (center, width, angle, pins))
        with self._lock:
            self._postings.append(posting)
        return posting

    def _load(self, url, tw, th):
        """On a worker: open the page and fetch its first picture -> (page, version, pixels)."""
        page = self.client.post(url, tw, th)
        got = self.client.bitmap(page.id, 0)
        return (page, got[0], decode_png(got[1])) if got else (page, 0, None)

    def page_of(self, flier: Flier) -> str | None:
        """The page id showing on ``flier`` (None if it is not a live flier)."""
        return self._pages.get(flier.id)

    @property
    def fliers(self) -> list[Flier]:
        return [f for f in self.board.fliers if f.id in self._pages]

    def remove(self, flier: Flier) -> None:
        """Remove a live flier from the board and close its page (in the background)."""
        if not isinstance(flier, Flier) or flier.board is not self.board or flier.id not in self._pages:
            raise ValueError(f"flier must be a live flier of this board, got {flier!r}")
        pid = self._pages.pop(flier.id)
        self._fliers.pop(pid, None)
        self.board.remove_flier(flier)
        with self._lock:
            self._versions.pop(pid, None)
            self._fresh.pop(pid, None)
        self._pool.submit(self._quiet, self.client.remove, pid)

    # ------------------------------------------------------------------ the frame loop
    def update(self) -> int:
        """Apply what has arrived (never waits): add fliers for loaded posts, and give fliers the
        newest picture of their page. Returns the number of pictures applied."""
        with self._lock:
            finished = [p for p in self._postings if p.done()]
            self._postings = [p for p in self._postings if not p.done()]
            fresh, self._fresh = self._fresh, {}
        for posting in finished:
            if posting.error is None:
                try:
                    self._add(posting)
                except (ValueError, TypeError) as exc:  # the board refused it: the frame loop goes on
                    posting._failed = exc
        applied = 0
        for pid, (version, pixels) in fresh.items():
            flier = self._fliers.get(pid)
            if flier is None or not flier.alive:
                continue
            self.board.set_image(flier, pixels)
            applied += 1
        self.texture_updates += applied
        return applied

    def _add(self, posting: Posting) -> None:
        page, version, image = posting._future.result()
        center, width, angle, pins = posting._place
        size = (width, width * page.height / page.width)
        flier = self.board.add_flier(size, (page.width, page.height), center=center, angle=angle, pins=pins,
                                     image=image)
        posting.flier, posting.page = flier, page
        self._pages[flier.id] = page.id
        self._fliers[page.id] = flier
        with self._lock:
            self._versions[page.id] = version

    def step(self, frames: int = 1) -> None:
        """Step the board ``frames`` frames, applying arrived posts and pictures before each."""
        frames = check_real("frames", frames, low=0, integer=True)
        for _ in range(frames):
            self.update()
            self.board.step(progress=False)

    def _poll(self) -> None:
        while not self._stop.wait(self.refresh):
            with self._lock:
                known = dict(self._versions)
            for pid, version in known.items():
                try:
                    got = self.client.bitmap(pid, version, timeout=max(2.0, 4 * self.refresh))
                    if got is None:
                        continue
                    pixels = decode_png(got[1])
                    pixels.flags.writeable = False
                except Exception as exc:  # a server hiccup or a closed page: note it, keep polling
                    self._note(exc)
                    continue
                with self._lock:
                    if pid in self._versions and got[0] > self._versions[pid]:
                        self._versions[pid] = got[0]
                        self._fresh[pid] = (got[0], pixels)

    # ------------------------------------------------------------------ touches
    def tap(self, point: Sequence[float]) -> Hit | None:
        """Pick the board at ``point`` (m); a tap on the printed side of a live flier is sent to
        its page as a click at the hit's (u, v), in the background. Returns the hit (or None)."""
        hit = self.board.pick(point)
        if hit is not None and hit.side == "front":
            pid = self._pages.get(hit.flier.id)
            if pid is not None:
                self._pool.submit(self._quiet, self.client.click, pid, *hit.uv)
        return hit

    def scroll(self, point: Sequence[float], dy: float) -> Hit | None:
        """Scroll the live page under ``point`` by ``dy`` px (positive: down), in the background."""
        dy = check_real("dy", dy)
        hit = self.board.pick(point)
        if hit is not None and hit.side == "front":
            pid = self._pages.get(hit.flier.id)
            if pid is not None:
                self._pool.submit(self._quiet, self.client.scroll, pid, *hit.uv, dy)
        return hit

    def _note(self, exc: BaseException) -> None:
        with self._lock:
            self.errors.append(exc)
            del self.errors[:-100]

    def _quiet(self, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:
            self._note(exc)

    def close(self) -> None:
        """Stop the background threads (the pages stay on the server)."""
        self._stop.set()
        self._poller.join(10.0)
        self._pool.shutdown(wait=False, cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
