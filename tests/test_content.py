"""Live content against a real Chromium and a local HTTP server on 127.0.0.1 that the tests start.

The browser tests are skipped where Chromium or Playwright is missing, unless
WARPBOARD_REQUIRE_BROWSER=1 (CI sets it), where they fail instead.
"""

import http.server
import os
import re
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import warpboard as wb
from warpboard.content import (ContentClient, LiveContent, PageLimit, PageLoadFailed, PageLoadTimeout, UnknownPage,
                               URLRefused, UrlPolicy, decode_png)

W, H = 320, 200  # page size, px
RED, BLUE, BLACK, WHITE, YELLOW = (255, 0, 0), (0, 0, 255), (0, 0, 0), (255, 255, 255), (255, 255, 0)
TOL = 30  # Chromium's colour management moves some primaries (0xff00 green came back as 232)

QUADRANTS = f"""<html><body style="margin:0">
<a href="/next" style="position:absolute;left:0;top:0;width:{W // 2}px;height:{H // 2}px;background:#f00"></a>
<div style="position:absolute;left:{W // 2}px;top:0;width:{W // 2}px;height:{H // 2}px;background:#00f"></div>
<div style="position:absolute;left:0;top:{H // 2}px;width:{W // 2}px;height:{H // 2}px;background:#000"></div>
<div style="position:absolute;left:{W // 2}px;top:{H // 2}px;width:{W // 2}px;height:{H // 2}px;background:#fff"></div>
</body></html>"""
PAGES = {
    "/quadrants": QUADRANTS,
    "/next": '<html><body style="margin:0;background:#ff0"></body></html>',
    "/hang": '<html><body style="margin:0;background:#0ff" onclick="for (;;) {}"></body></html>',  # hangs on a click
    "/popup": '<html><body style="margin:0;background:#f0f"><script>window.open("/next")</script></body></html>',
    "/blink": '<html><body style="margin:0"><script>let n = 0; setInterval(() => { document.body.style.background ='
              ' (n++ % 2) ? "#f00" : "#00f" }, 150)</script></body></html>',
}


class _Site(http.server.BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    hits: list = []

    def log_message(self, *a):
        pass

    def do_GET(self):
        _Site.hits.append(self.path)
        if self.path == "/redirect":  # to another loopback address, which the policy refuses
            self.send_response(302)
            self.send_header("Location", f"http://127.0.0.2:{self.server.server_address[1]}/secret")
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        if self.path == "/slow":  # headers and half a page, then nothing: never finishes loading
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", "100000")
            self.end_headers()
            self.wfile.write(b"<html><body>loading")
            self.wfile.flush()
            time.sleep(30)
            return
        if self.path == "/download":  # a file, not a page: downloads are refused
            data = b"\x00" * 1000
            self.send_response(200)
            self.send_header("Content-Type", "application/octet-stream")
            self.send_header("Content-Disposition", 'attachment; filename="x.bin"')
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
            return
        body = PAGES.get(self.path)
        if body is None:
            self.send_response(404)
            self.send_header("Content-Length", "0")
            self.end_headers()
            return
        data = body.encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)


@pytest.fixture(scope="module")
def site():
    """A local site on every interface (so that a redirect to 127.0.0.2 would reach it if allowed)."""
    srv = http.server.ThreadingHTTPServer(("0.0.0.0", 0), _Site)
    srv.daemon_threads = True
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def _need_browser():
    try:
        import playwright  # noqa: F401

        from warpboard.content import find_chromium

        find_chromium()
    except (ImportError, FileNotFoundError) as exc:
        if os.environ.get("WARPBOARD_REQUIRE_BROWSER") == "1":
            raise
        pytest.skip(f"no browser for live content: {exc}")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A content server in its own process (as deployed: the browser never competes with the
    board for this process's interpreter), over a real Chromium, allowed to open 127.0.0.1."""
    _need_browser()
    log = tmp_path_factory.mktemp("content") / "server.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "warpboard.content", "--port", "0", "--allow", "127.0.0.1",
                                 "--load-timeout", "4", "--max-pages", "6", "--refresh", "0.1",
                                 "--capture-timeout", "1.5", "--quiet"], stdout=subprocess.PIPE, stderr=err, text=True)
    line = proc.stdout.readline()
    match = re.search(r"on (http://\S+)", line)
    if match is None:
        proc.kill()
        raise RuntimeError(f"content server did not start: {line!r} {log.read_text()[-2000:]}")
    yield match.group(1)
    proc.terminate()
    proc.wait(20)


@pytest.fixture
def client(server):
    c = ContentClient(server, timeout=20)
    yield c
    for p in c.pages():
        c.remove(p.id)


def _close(a, b):
    return np.all(np.abs(np.asarray(a[:3], dtype=int) - np.asarray(b, dtype=int)) <= TOL)


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    return port


def _until(cond, step, timeout=10.0):
    """Call ``step()`` (a frame of the board) until ``cond()``; returns the frames stepped."""
    end, frames = time.monotonic() + timeout, 0
    while not cond():
        if time.monotonic() > end:
            raise AssertionError("condition not met in time")
        step()
        frames += 1
        time.sleep(0.001)  # a board runs at a frame rate, not flat out
    return frames


def _world(flier, uv):
    """Board point of texture coordinate ``uv`` on an unrotated flat flier."""
    return (flier.center[0] + (uv[0] - 0.5) * flier.size[0], flier.center[1] + (uv[1] - 0.5) * flier.size[1])


# ------------------------------------------------------------------------- policy (no browser)
@pytest.mark.parametrize("url", ["file:///etc/passwd", "data:text/html,<b>x</b>", "javascript:alert(1)",
                                 "ftp://example.com/", "chrome://settings", "about:blank", "ws://example.com/",
                                 "example.com", "http://", "http://user:pw@example.com/", "http://exa mple.com/",
                                 "http://example.com:99999/"])
def test_policy_refuses_bad_urls(url):
    with pytest.raises(URLRefused) as err:
        UrlPolicy().split(url)
    assert isinstance(err.value, ValueError)


@pytest.mark.parametrize("address", ["127.0.0.1", "127.0.0.2", "10.1.2.3", "172.16.0.1", "192.168.1.1",
                                     "169.254.169.254", "100.64.0.1", "0.0.0.0", "224.0.0.1", "::1", "fe80::1",
                                     "fc00::1", "::ffff:127.0.0.1", "255.255.255.255"])
def test_policy_refuses_private_addresses(address):
    policy = UrlPolicy()
    assert not policy.address_allowed(address)
    with pytest.raises(URLRefused, match=address.replace(".", r"\.")):
        policy.check_addresses("somewhere", [address])
    url_host = f"[{address}]" if ":" in address else address
    with pytest.raises(URLRefused):
        policy.check(f"http://{url_host}/")


def test_policy_allows_public_and_listed_networks():
    policy = UrlPolicy(allow=("127.0.0.1", "10.0.0.0/8"))
    assert policy.address_allowed("8.8.8.8") and policy.address_allowed("2001:4860:4860::8888")
    assert policy.address_allowed("127.0.0.1") and policy.address_allowed("10.200.3.4")
    assert not policy.address_allowed("127.0.0.2") and not policy.address_allowed("192.168.0.1")
    with pytest.raises(URLRefused, match="192.168.0.1"):  # one refused address refuses the host
        policy.check_addresses("mixed", ["8.8.8.8", "192.168.0.1"])
    assert policy.check("http://127.0.0.1:8000/x") == "http://127.0.0.1:8000/x"
    with pytest.raises(URLRefused, match="port 8000"):
        UrlPolicy(allow=("127.0.0.1",), ports=(80, 443)).check("http://127.0.0.1:8000/")
    with pytest.raises(ValueError, match="not-a-net"):
        UrlPolicy(allow=("not-a-net",))
    with pytest.raises(TypeError, match="string"):
        UrlPolicy(allow="127.0.0.1")
    with pytest.raises(TypeError, match="url must be a string"):
        UrlPolicy().split(42)


# ------------------------------------------------------------------------- the page host
def test_texture_matches_page_layout(client, site):
    page = client.post(site + "/quadrants", W, H)
    assert (page.width, page.height, page.version) == (W, H, 1)
    version, png = client.bitmap(page.id)
    px = decode_png(png)
    assert px.shape[:2] == (H, W)
    for (x, y), color in {(W // 4, H // 4): RED, (3 * W // 4, H // 4): BLUE, (W // 4, 3 * H // 4): BLACK,
                          (3 * W // 4, 3 * H // 4): WHITE}.items():
        assert _close(px[y, x], color), (x, y, px[y, x], color)
    assert client.bitmap(page.id, since=version) is None  # nothing new: 304
    assert [p.id for p in client.pages()] == [page.id]


def test_refused_and_failing_pages_give_clear_errors(client, site):
    before = len(_Site.hits)
    with pytest.raises(URLRefused, match="scheme file"):
        client.post("file:///etc/passwd", W, H)
    with pytest.raises(URLRefused, match="127.0.0.2"):
        client.post(site.replace("127.0.0.1", "127.0.0.2") + "/quadrants", W, H)
    with pytest.raises(URLRefused, match="127.0.0.2"):  # a redirect to a refused address
        client.post(site + "/redirect", W, H)
    assert "/secret" not in _Site.hits[before:]
    with pytest.raises(PageLoadFailed, match="cannot connect"):
        client.post(f"http://127.0.0.1:{_closed_port()}/", W, H)
    with pytest.raises(PageLoadFailed, match="HTTP 404"):
        client.post(site + "/missing", W, H)
    with pytest.raises(PageLoadFailed, match="[Dd]ownload"):
        client.post(site + "/download", W, H)
    t0 = time.monotonic()
    with pytest.raises(PageLoadTimeout, match="did not finish loading within 4 s"):
        client.post(site + "/slow", W, H)
    assert time.monotonic() - t0 < 10
    with pytest.raises(ValueError, match="width"):
        client.post(site + "/quadrants", 100000, H)
    with pytest.raises(UnknownPage, match="p999"):
        client.bitmap("p999")
    page = client.post(site + "/quadrants", W, H)
    with pytest.raises(ValueError, match="event type"):
        client._json("POST", f"/pages/{page.id}/events", {"type": "drag"})
    with pytest.raises(ValueError, match="u must be"):
        client.click(page.id, 1.5, 0.5)
    assert [p.id for p in client.pages()] == [page.id]  # failures keep nothing


def test_page_cap_and_popups(client, site):
    pages = [client.post(site + "/popup", 64, 64) for _ in range(6)]
    with pytest.raises(PageLimit, match="maximum of 6"):
        client.post(site + "/quadrants", 64, 64)
    assert len(client.pages()) == 6
    client.remove(pages[0].id)
    with pytest.raises(UnknownPage):
        client.info(pages[0].id)
    assert client.post(site + "/quadrants", 64, 64).version == 1
    for p in pages[1:]:  # each page's pop-up was closed; the page itself stayed where it was
        info = client.info(p.id)
        assert info.popups == 1 and info.current.endswith("/popup")


# ------------------------------------------------------------------------- the board side
def test_tap_on_link_navigates_and_texture_follows(client, site):
    board = wb.Board(device="cpu")
    with LiveContent(board, client, refresh=0.05) as live:
        posting = live.post(site + "/quadrants", center=(1.0, 0.6), width=0.32, texture_size=(W, H),
                            pins=[(0.0, 1.0), (1.0, 1.0)])
        frames = _until(posting.done, live.step)
        live.update()
        flier = posting.flier
        assert flier is not None and flier.texture_size == (W, H)
        assert flier.shape == wb.grid_shape((W, H))  # the page's size set the particle grid
        assert flier.size[1] == pytest.approx(0.32 * H / W)
        assert _close(flier.image[H // 4, W // 4], RED)
        hit = live.tap(_world(flier, (0.25, 0.75)))  # the link: the page's top-left quadrant
        assert hit.flier is flier and hit.side == "front"
        assert hit.uv == pytest.approx((0.25, 0.75), abs=0.02)
        frames += _until(lambda: _close(flier.image[3 * H // 4, 3 * W // 4], YELLOW), live.step)
        assert client.info(live.page_of(flier)).current.endswith("/next")
        assert live.texture_updates >= 1 and not live.errors
        assert live.tap((0.05, 0.05)) is None  # bare board: nothing clicked
    assert board.frame >= frames > 0


def test_failures_never_stall_the_board(client, site):
    board = wb.Board(device="cpu")
    with LiveContent(board, client, refresh=0.05) as live:
        with pytest.raises(URLRefused, match="javascript"):
            live.post("javascript:alert(1)", center=(0.5, 0.5))
        slow = live.post(site + "/slow", center=(0.5, 0.5))
        refused = live.post(site + "/redirect", center=(0.9, 0.5))
        gone = live.post(f"http://127.0.0.1:{_closed_port()}/", center=(1.3, 0.5))
        top = [(0.0, 1.0), (1.0, 1.0)]
        hang = live.post(site + "/hang", center=(0.5, 0.8), texture_size=(W, H), pins=top)
        good = live.post(site + "/blink", center=(1.5, 0.8), texture_size=(W, H), pins=top)
        start = board.frame
        _until(lambda: all(p.done() for p in (slow, refused, gone, hang, good)), live.step, timeout=20)
        live.update()  # add what finished during the last frame
        assert board.frame - start > 5  # the board ran while the pages loaded or failed
        assert isinstance(slow.error, PageLoadTimeout) and isinstance(refused.error, URLRefused)
        assert isinstance(gone.error, PageLoadFailed)
        assert slow.flier is None and refused.flier is None and gone.flier is None
        assert hang.flier is not None and good.flier is not None
        assert board.flier_count == 2
        # a tap hangs one page: it turns unresponsive while the blinking one keeps refreshing and the board runs
        assert live.tap(_world(hang.flier, (0.5, 0.3))).flier is hang.flier
        hung, alive = live.page_of(hang.flier), live.page_of(good.flier)
        _until(lambda: client.info(hung).state == "unresponsive", live.step, timeout=10)
        seen, frame = live.texture_updates, board.frame
        _until(lambda: live.texture_updates >= seen + 3, live.step, timeout=10)
        assert board.frame > frame and client.info(alive).state == "live"
        assert good.flier.image_version >= 3 and hang.flier.image_version == 0
        with pytest.raises(PageLoadTimeout):
            slow.wait(0)


def test_set_image_versions_and_validation():
    board = wb.Board(device="cpu")
    f = board.add_flier((0.3, 0.2), (64, 32), center=(1.0, 0.6))
    img = np.zeros((32, 64, 3), np.uint8)
    board.set_image(f, img)
    assert f.image_version == 1 and f.image is not img and not f.image.flags.writeable
    img[:] = 255  # the board kept its own copy
    assert f.image.max() == 0
    with pytest.raises(TypeError, match="uint8"):
        board.set_image(f, np.zeros((4, 4), np.float32))
    with pytest.raises(ValueError, match="shape"):
        board.set_image(f, np.zeros((4, 4, 5), np.uint8))
    assert f.image_version == 1
    board.set_image(f, None)
    assert f.image is None and f.image_version == 2
