"""Live pages in a real browser: the system's Chromium driven by Playwright.

:class:`PageHost` runs Playwright's asyncio API on its own thread, so its methods can be called
from any thread (the HTTP server's, a test's) and a slow or hung page only ever holds up the
caller waiting on it, never another page. Each page lives in its own browser context (no shared
cookies or storage, its own renderer process), with a viewport of its flier's texture size.

A capture task per page takes a screenshot every ``refresh`` seconds (and soon after every
event); a screenshot that differs from the last one bumps the page's ``version``. Downloads are
refused, pop-ups closed at once, dialogs dismissed, and every connection goes through the
:class:`~warpboard.content.proxy.GuardProxy`.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import hashlib
import itertools
import os
import shutil
import threading
from dataclasses import dataclass

from ..config import check_real
from .policy import HostUnreachable, URLRefused, UrlPolicy
from .proxy import REFUSED_HEADER, GuardProxy

MIN_TEXTURE = 16  #: smallest page side, px
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


class ContentError(RuntimeError):
    """A page could not be opened, captured or driven (see the subclasses)."""


class PageLoadTimeout(ContentError, TimeoutError):
    """A page that did not finish loading within the load timeout."""


class PageLoadFailed(ContentError, ConnectionError):
    """A page that could not be loaded (unreachable host, connection refused, HTTP error)."""


class PageLimit(ContentError):
    """The host already holds its maximum number of pages."""


class UnknownPage(ContentError, KeyError):
    """A page id the host does not hold (never opened, or closed)."""

    def __str__(self):
        return str(self.args[0]) if self.args else "unknown page"


def find_chromium(executable=None) -> str:
    """The Chromium executable: ``executable``, else ``$WARPBOARD_CHROMIUM``, else the first of
    ``chromium``, ``chromium-browser``, ``google-chrome`` on the PATH (FileNotFoundError if none)."""
    candidate = executable or os.environ.get("WARPBOARD_CHROMIUM")
    if candidate:
        path = shutil.which(candidate) or (candidate if os.path.isfile(candidate) else None)
        if path is None:
            raise FileNotFoundError(f"Chromium executable not found: {candidate!r}")
        return path
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    raise FileNotFoundError("no Chromium found on the PATH (install it with `apt-get install -y chromium`, "
                            "or set WARPBOARD_CHROMIUM to its path)")


@dataclass
class PageInfo:
    """A hosted page: ``id``, the posted ``url``, the ``current`` url (after clicks), texture
    ``width``/``height`` px, bitmap ``version`` (1 after loading), ``state`` ("live",
    "unresponsive" when its last capture timed out, "crashed")."""

    id: str
    url: str
    current: str
    width: int
    height: int
    version: int
    state: str
    popups: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


class _Page:
    def __init__(self, pid, url, width, height, context, page):
        self.id, self.url, self.width, self.height = pid, url, width, height
        self.context, self.page = context, page
        self.version = 0
        self.png = b""
        self.digest = b""
        self.state = "live"
        self.popups = 0
        self.poke = asyncio.Event()
        self.task = None
        self.lock = asyncio.Lock()  # one screenshot or event at a time

    def info(self) -> PageInfo:
        return PageInfo(self.id, self.url, self.page.url, self.width, self.height, self.version, self.state,
                        self.popups)


class PageHost:
    """Pages of a Chromium browser, one per flier.

    Args:
        policy: which URLs and addresses may be opened (:class:`UrlPolicy`; default: public only).
        executable: Chromium's path (see :func:`find_chromium`).
        load_timeout: seconds a page may take to load before :class:`PageLoadTimeout`.
        max_pages: pages held at once (:class:`PageLimit` beyond).
        max_texture: largest page side, px.
        refresh: seconds between captures of a page.
        capture_timeout: seconds a screenshot may take before the page counts as unresponsive.
    """

    def __init__(self, policy: UrlPolicy | None = None, *, executable=None, load_timeout: float = 15.0,
                 max_pages: int = 32, max_texture: int = 2048, refresh: float = 0.5, capture_timeout: float = 5.0):
        if policy is not None and not isinstance(policy, UrlPolicy):
            raise TypeError(f"policy must be a UrlPolicy, got {type(policy).__name__}")
        self.policy = policy or UrlPolicy()
        self.load_timeout = check_real("load_timeout", load_timeout, low=0.0, low_open=True)
        self.max_pages = check_real("max_pages", max_pages, low=1, integer=True)
        self.max_texture = check_real("max_texture", max_texture, low=MIN_TEXTURE, integer=True)
        self.refresh = check_real("refresh", refresh, low=0.0, low_open=True)
        self.capture_timeout = check_real("capture_timeout", capture_timeout, low=0.0, low_open=True)
        self.executable = find_chromium(executable)
        self._ids = itertools.count(1)
        self._pages: dict[str, _Page] = {}
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="warpboard-browser", daemon=True)
        self._thread.start()
        self._closed = False
        try:
            self._call(self._start(), 60.0)
        except BaseException:
            self._loop.call_soon_threadsafe(self._loop.stop)
            raise

    # ------------------------------------------------------------------------ plumbing
    def _call(self, coro, timeout: float):
        if self._closed:
            coro.close()
            raise ContentError("the page host is closed")
        future = asyncio.run_coroutine_threadsafe(coro, self._loop)
        try:
            return future.result(timeout)
        except concurrent.futures.TimeoutError:
            if future.done():  # the coroutine's own TimeoutError (PageLoadTimeout), not ours
                raise
            future.cancel()
            raise ContentError(f"the browser did not answer within {timeout:g} s") from None

    async def _start(self):
        from playwright.async_api import async_playwright

        self.proxy = GuardProxy(self.policy)
        port = await self.proxy.start()
        self._pw = await async_playwright().start()
        self._browser = await self._pw.chromium.launch(
            executable_path=self.executable,
            args=["--no-sandbox", "--disable-dev-shm-usage", "--force-color-profile=srgb",
                  "--hide-scrollbars", "--mute-audio", "--disable-background-networking",
                  "--disable-quic", "--force-webrtc-ip-handling-policy=disable_non_proxied_udp",  # no way around the proxy
                  f"--proxy-server=http://127.0.0.1:{port}", "--proxy-bypass-list=<-loopback>"],
        )

    def close(self) -> None:
        """Close every page and the browser (idempotent)."""
        if self._closed:
            return
        try:
            self._call(self._shutdown(), 30.0)
        finally:
            self._closed = True
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(10.0)

    async def _shutdown(self):
        for p in list(self._pages.values()):
            await self._drop(p)
        await self._browser.close()
        await self._pw.stop()
        await self.proxy.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------------ pages
    def open(self, url: str, width: int = 1024, height: int = 768) -> PageInfo:
        """Open ``url`` in a new page of ``width`` x ``height`` px and wait for it to load and for
        its first capture. Raises URLRefused (ValueError), PageLimit, PageLoadTimeout or
        PageLoadFailed; nothing is kept on failure."""
        self.policy.split(url)  # scheme and form first: a clear error without touching the network
        w = check_real("width", width, low=MIN_TEXTURE, high=self.max_texture, integer=True)
        h = check_real("height", height, low=MIN_TEXTURE, high=self.max_texture, integer=True)
        if len(self._pages) >= self.max_pages:
            raise PageLimit(f"the host already holds its maximum of {self.max_pages} pages")
        self.policy.check(url)
        return self._call(self._open(url, w, h), self.load_timeout + self.capture_timeout + 10.0)

    async def _open(self, url, w, h) -> PageInfo:
        context = await self._browser.new_context(viewport={"width": w, "height": h}, device_scale_factor=1,
                                                  accept_downloads=False, service_workers="block")
        page = await context.new_page()
        p = _Page(f"p{next(self._ids)}", url, w, h, context, page)
        context.on("page", lambda extra: self._popup(p, extra))
        page.on("dialog", lambda d: asyncio.ensure_future(d.dismiss()))
        page.on("crash", lambda _: setattr(p, "state", "crashed"))
        statuses = []  # of the main frame's documents (Chromium fails an empty error page without one)
        page.on("response", lambda r: statuses.append(r.status) if r.frame == page.main_frame
                and r.request.resource_type == "document" else None)
        try:
            try:
                response = await page.goto(url, wait_until="load", timeout=self.load_timeout * 1000)
            except Exception as exc:  # playwright's TimeoutError and Error
                if type(exc).__name__ == "TimeoutError":
                    raise PageLoadTimeout(f"{url!r} did not finish loading within {self.load_timeout:g} s") from None
                if statuses and statuses[-1] >= 400:
                    raise PageLoadFailed(f"{url!r} answered HTTP {statuses[-1]}") from None
                raise PageLoadFailed(f"{url!r} could not be loaded: {str(exc).splitlines()[0]}") from None
            if response is not None:
                refused = response.headers.get(REFUSED_HEADER.lower())
                if refused:
                    raise (URLRefused if response.status == 403 else HostUnreachable)(
                        f"{url!r} led to a refused address: {refused}")
                if response.status >= 400:
                    raise PageLoadFailed(f"{url!r} answered HTTP {response.status}")
            await self._capture(p)
        except BaseException:
            await context.close()
            raise
        self._pages[p.id] = p
        p.task = asyncio.ensure_future(self._capture_loop(p))
        return p.info()

    @staticmethod
    def _popup(p: _Page, extra) -> None:
        p.popups += 1
        asyncio.ensure_future(extra.close())

    def close_page(self, pid: str) -> None:
        """Close page ``pid`` (UnknownPage if it is not held)."""
        self._call(self._close_page(pid), 30.0)

    async def _close_page(self, pid):
        await self._drop(self._get(pid))

    async def _drop(self, p: _Page) -> None:
        self._pages.pop(p.id, None)
        if p.task is not None:
            p.task.cancel()
        try:
            await asyncio.wait_for(p.context.close(), 10.0)
        except Exception:
            pass

    def _get(self, pid) -> _Page:
        p = self._pages.get(pid) if isinstance(pid, str) else None
        if p is None:
            raise UnknownPage(f"no page {pid!r}")
        return p

    def pages(self) -> list[PageInfo]:
        """Every held page."""
        return self._call(self._infos(), 10.0)

    async def _infos(self):
        return [p.info() for p in self._pages.values()]

    def info(self, pid: str) -> PageInfo:
        return self._call(self._info(pid), 10.0)

    async def _info(self, pid):
        return self._get(pid).info()

    def bitmap(self, pid: str) -> tuple[int, bytes]:
        """(version, PNG bytes) of page ``pid``'s latest capture."""
        return self._call(self._bitmap(pid), 10.0)

    async def _bitmap(self, pid):
        p = self._get(pid)
        return p.version, p.png

    # ------------------------------------------------------------------------ capture
    async def _capture(self, p: _Page) -> bool:
        async with p.lock:
            try:
                png = await asyncio.wait_for(p.page.screenshot(type="png", timeout=self.capture_timeout * 1000),
                                             self.capture_timeout + 1.0)
            except Exception:
                if p.state != "crashed":
                    p.state = "unresponsive"
                if p.version == 0:
                    raise PageLoadTimeout(f"{p.url!r} loaded but could not be captured within "
                                          f"{self.capture_timeout:g} s") from None
                return False
        p.state = "live"
        digest = hashlib.sha256(png).digest()
        if digest != p.digest:
            p.digest, p.png = digest, png
            p.version += 1
            return True
        return False

    async def _capture_loop(self, p: _Page) -> None:
        while True:
            try:
                await asyncio.wait_for(p.poke.wait(), self.refresh)
            except asyncio.TimeoutError:
                pass
            p.poke.clear()
            if p.state == "crashed":
                continue
            try:
                await self._capture(p)
            except asyncio.CancelledError:
                raise
            except Exception:
                pass

    # ------------------------------------------------------------------------ events
    def click(self, pid: str, u: float, v: float) -> None:
        """Click page ``pid`` at texture coordinate (u, v) (u to the right, v up, both in [0, 1];
        the pixel is ``(u * width, (1 - v) * height)``). Returns once the click is delivered; a
        navigation it starts goes on in the page, and the captures show it."""
        u = check_real("u", u, low=0.0, high=1.0)
        v = check_real("v", v, low=0.0, high=1.0)
        self._call(self._event(pid, "click", u, v, 0.0), self.capture_timeout + 5.0)

    def scroll(self, pid: str, u: float, v: float, dy: float) -> None:
        """Scroll page ``pid`` by ``dy`` px (positive: down) with the pointer at (u, v)."""
        u = check_real("u", u, low=0.0, high=1.0)
        v = check_real("v", v, low=0.0, high=1.0)
        dy = check_real("dy", dy, low=-100000.0, high=100000.0)
        self._call(self._event(pid, "scroll", u, v, dy), self.capture_timeout + 5.0)

    async def _event(self, pid, kind, u, v, dy):
        p = self._get(pid)
        x = min(u * p.width, p.width - 0.5)
        y = min((1.0 - v) * p.height, p.height - 0.5)
        async with p.lock:
            try:
                if kind == "click":
                    await asyncio.wait_for(p.page.mouse.click(x, y), self.capture_timeout)
                else:
                    await asyncio.wait_for(p.page.mouse.move(x, y), self.capture_timeout)
                    await asyncio.wait_for(p.page.mouse.wheel(0, dy), self.capture_timeout)
            except asyncio.TimeoutError:
                p.state = "unresponsive"
                raise ContentError(f"page {pid} did not take the {kind} within {self.capture_timeout:g} s") from None
        p.poke.set()
        self._loop.call_later(0.15, p.poke.set)  # and again once a navigation has had time to paint

