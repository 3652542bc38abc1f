"""A guarding HTTP proxy between the board's browser and the network.

Chromium is started with ``--proxy-server`` pointing here (loopback included), so every
connection it makes (the page, its redirects, sub-resources, followed links, web sockets)
arrives as ``CONNECT host:port`` (https, wss) or an absolute-form request (http). The proxy
resolves the host itself, checks every address with the :class:`~warpboard.content.policy.UrlPolicy`,
and connects to the address it checked. A refused connection gets ``403`` with the header
``X-Warpboard-Refused`` and the reason; the browser shows it as the page.

One upstream connection per client request for plain http (``Connection: close``), so a kept-
alive browser connection can never carry a second request to another host.
"""

from __future__ import annotations

import asyncio
import socket
from urllib.parse import urlsplit

from .policy import HostUnreachable, URLRefused, UrlPolicy

REFUSED_HEADER = "X-Warpboard-Refused"
MAX_HEADER_BYTES = 64 * 1024
_HOP_HEADERS = {"connection", "proxy-connection", "keep-alive", "proxy-authorization", "te", "trailer", "upgrade"}


class GuardProxy:
    """An asyncio proxy server on 127.0.0.1 (an ephemeral port) enforcing ``policy``.

    ``refused`` counts refused connections (by host), for tests and logs."""

    def __init__(self, policy: UrlPolicy, *, connect_timeout: float = 10.0):
        self.policy = policy
        self.connect_timeout = connect_timeout
        self.refused: dict[str, int] = {}
        self._server = None
        self._tasks: set = set()  # connections being served
        self.port = None

    async def start(self) -> int:
        self._server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        self.port = self._server.sockets[0].getsockname()[1]
        return self.port

    async def stop(self) -> None:
        if self._server is not None:
            self._server.close()
            for task in list(self._tasks):
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            await self._server.wait_closed()
            self._server = None

    async def _open(self, host: str, port: int):
        """Resolve, check and connect; returns (reader, writer)."""
        loop = asyncio.get_running_loop()
        self.policy.check_port(host, port)
        try:
            infos = await loop.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        except socket.gaierror as exc:
            raise HostUnreachable(f"cannot resolve host {host!r}: {exc.strerror}") from None
        addresses = self.policy.check_addresses(host, [i[4][0] for i in infos])
        last = None
        for address in addresses:
            try:
                return await asyncio.wait_for(asyncio.open_connection(address, port), self.connect_timeout)
            except (OSError, asyncio.TimeoutError) as exc:
                last = exc
        raise HostUnreachable(f"cannot connect to {host}:{port}: {last}")

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
        upstream = None
        try:
            head = await reader.readuntil(b"\r\n\r\n")
            if len(head) > MAX_HEADER_BYTES:
                raise ValueError("header too large")
            lines = head.decode("latin-1").split("\r\n")
            method, target, version = lines[0].split(" ", 2)
            if method.upper() == "CONNECT":
                host, _, port = target.rpartition(":")
                host = host.strip("[]")
                try:
                    up_r, upstream = await self._open(host, int(port))
                except (URLRefused, HostUnreachable, ValueError) as exc:
                    await self._deny(writer, host, exc)
                    return
                writer.write(b"HTTP/1.1 200 Connection established\r\n\r\n")
                await writer.drain()
                await _pipe_both(reader, writer, up_r, upstream)
                return
            parts = urlsplit(target)
            if parts.scheme.lower() != "http" or not parts.hostname:
                await self._deny(writer, target, URLRefused(f"only http requests are proxied, got {target!r}"))
                return
            try:
                up_r, upstream = await self._open(parts.hostname, parts.port or 80)
            except (URLRefused, HostUnreachable, ValueError) as exc:
                await self._deny(writer, parts.hostname, exc)
                return
            path = parts.path or "/"
            if parts.query:
                path += "?" + parts.query
            headers = [h for h in lines[1:] if h and h.split(":", 1)[0].strip().lower() not in _HOP_HEADERS]
            request = "\r\n".join([f"{method} {path} {version}", *headers, "Connection: close", "", ""])
            upstream.write(request.encode("latin-1"))
            await upstream.drain()
            await _pipe_both(reader, writer, up_r, upstream)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError, ValueError,
                asyncio.CancelledError):
            pass
        finally:
            for w in (writer, upstream):
                if w is not None:
                    w.close()

    async def _deny(self, writer, host, exc) -> None:
        self.refused[str(host)] = self.refused.get(str(host), 0) + 1
        reason = str(exc).replace("\r", " ").replace("\n", " ")
        body = f"<html><body><h1>Refused by the board</h1><p>{_escape(reason)}</p></body></html>".encode()
        status = "403 Forbidden" if isinstance(exc, URLRefused) else "502 Bad Gateway"
        writer.write((f"HTTP/1.1 {status}\r\nContent-Type: text/html\r\nContent-Length: {len(body)}\r\n"
                      f"{REFUSED_HEADER}: {reason[:300]}\r\nConnection: close\r\n\r\n").encode("latin-1", "replace") + body)
        await writer.drain()


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while True:
            data = await reader.read(65536)
            if not data:
                break
            writer.write(data)
            await writer.drain()
    except (ConnectionError, asyncio.CancelledError):
        pass
    finally:
        try:
            writer.write_eof()
        except (OSError, RuntimeError):
            pass


async def _pipe_both(cr, cw, ur, uw) -> None:
    """Copy client->upstream and upstream->client until either side closes (the upstream after
    its response, as asked by ``Connection: close``; the client when its page is gone)."""
    tasks = {asyncio.ensure_future(_pipe(cr, uw)), asyncio.ensure_future(_pipe(ur, cw))}
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
