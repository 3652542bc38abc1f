"""Which addresses the board's browser may open.

A public board opens whatever strangers post, so a URL is accepted only if its scheme is http or
https and every address its host resolves to is public: loopback, private, link-local, shared
(CGNAT), multicast, reserved and unspecified ranges are refused unless a network is explicitly
allowed. The same check runs twice: on the posted URL (a clear :class:`URLRefused` to the
poster) and on every connection the browser makes, in :mod:`warpboard.content.proxy` (so a
redirect, a sub-resource or a followed link cannot reach a refused address either, and the
address checked is the address connected: no DNS rebinding between check and use).
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass, field
from urllib.parse import urlsplit

ALLOWED_SCHEMES = ("http", "https")
MAX_URL_LENGTH = 4096


class URLRefused(ValueError):
    """A URL the content server will not open (bad scheme, refused address, malformed)."""


def _networks(values) -> tuple:
    nets = []
    for v in values:
        try:
            nets.append(ipaddress.ip_network(str(v), strict=False))
        except ValueError:
            raise ValueError(f"allow must hold IP networks such as '127.0.0.1' or '10.0.0.0/8', got {v!r}") from None
    return tuple(nets)


@dataclass(frozen=True)
class UrlPolicy:
    """The URL and address rules of a content server.

    Args:
        allow: networks (``"127.0.0.1"``, ``"10.1.0.0/16"``) allowed although not public; the
            tests allow ``127.0.0.1`` for their own server.
        ports: allowed ports (empty: any).
    """

    allow: tuple = ()
    ports: tuple = ()
    _nets: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if isinstance(self.allow, str):
            raise TypeError(f"allow must be a sequence of networks, got the string {self.allow!r}")
        object.__setattr__(self, "allow", tuple(self.allow))
        object.__setattr__(self, "_nets", _networks(self.allow))
        for p in self.ports:
            if isinstance(p, bool) or not isinstance(p, int) or not 0 < p < 65536:
                raise ValueError(f"ports must hold integers in 1..65535, got {p!r}")
        object.__setattr__(self, "ports", tuple(self.ports))

    # ------------------------------------------------------------------------------ checks
    def split(self, url) -> tuple[str, str, int]:
        """(scheme, host, port) of ``url`` after the scheme, length and port checks; raises
        :class:`URLRefused` (a ValueError) naming the URL."""
        if not isinstance(url, str):
            raise TypeError(f"url must be a string, got {type(url).__name__}")
        if len(url) > MAX_URL_LENGTH:
            raise URLRefused(f"url is longer than {MAX_URL_LENGTH} characters ({len(url)})")
        if any(ord(ch) < 33 for ch in url):
            raise URLRefused(f"url must not contain spaces or control characters: {url!r}")
        try:
            parts = urlsplit(url)
            port = parts.port
        except ValueError as exc:
            raise URLRefused(f"malformed url {url!r}: {exc}") from None
        scheme = parts.scheme.lower()
        if scheme not in ALLOWED_SCHEMES:
            raise URLRefused(f"only http and https URLs are opened, got scheme {scheme + ':' if scheme else 'none'} "
                             f"in {url!r}")
        host = parts.hostname
        if not host:
            raise URLRefused(f"url has no host: {url!r}")
        if parts.username is not None or parts.password is not None:
            raise URLRefused(f"url must not carry a user name or password: {url!r}")
        port = port or (443 if scheme == "https" else 80)
        self.check_port(host, port)
        return scheme, host, port

    def check_port(self, host: str, port: int) -> None:
        if self.ports and port not in self.ports:
            raise URLRefused(f"port {port} of host {host!r} is not allowed (allowed: {list(self.ports)})")

    def address_allowed(self, address: str) -> bool:
        """Whether the browser may connect to IP ``address``."""
        ip = ipaddress.ip_address(address.split("%")[0])
        if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
            ip = ip.ipv4_mapped
        if any(ip in net for net in self._nets):
            return True
        return ip.is_global and not ip.is_multicast

    def check_addresses(self, host: str, addresses) -> list[str]:
        """``addresses`` (strings) if every one is allowed, else :class:`URLRefused` naming the
        first refused one (a host that resolves to one private address is refused outright)."""
        addresses = list(dict.fromkeys(addresses))
        if not addresses:
            raise URLRefused(f"host {host!r} has no address")
        for a in addresses:
            if not self.address_allowed(a):
                raise URLRefused(f"host {host!r} resolves to {a}, a loopback, private, link-local or reserved "
                                 f"address; such addresses are refused unless allowed (UrlPolicy(allow=...))")
        return addresses

    def resolve(self, host: str, port: int) -> list[str]:
        """Resolve ``host`` and check its addresses (blocking; see :meth:`check_addresses`)."""
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        except socket.gaierror as exc:
            raise HostUnreachable(f"cannot resolve host {host!r}: {exc.strerror}") from None
        return self.check_addresses(host, [i[4][0] for i in infos])

    def check(self, url) -> str:
        """``url`` if the board may open it (scheme, port and the host's resolved addresses),
        else :class:`URLRefused`; an unknown host raises :class:`HostUnreachable`."""
        _, host, port = self.split(url)
        self.resolve(host, port)
        return url


class HostUnreachable(ConnectionError):
    """A host that cannot be resolved or connected to."""
