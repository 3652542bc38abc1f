"""Live content: any URL becomes a flier whose picture is the real page, and taps on it click the page.

Server side (a real Chromium driven by Playwright; install with ``pip install -e ".[content]"``
and ``apt-get install -y chromium``): :class:`PageHost` holds the pages, :class:`ContentServer`
serves them over HTTP (``python -m warpboard.content``). Board side: :class:`ContentClient`
talks to the server and :class:`LiveContent` keeps a board's fliers in step with their pages.
Every URL and every connection the browser makes is checked by a :class:`UrlPolicy`.
"""

from .browser import (ContentError, PageHost, PageInfo, PageLimit, PageLoadFailed, PageLoadTimeout, UnknownPage,
                      find_chromium)
from .client import ContentClient, LiveContent, Posting, decode_png
from .policy import HostUnreachable, URLRefused, UrlPolicy
from .server import ContentServer

__all__ = ["ContentClient", "ContentError", "ContentServer", "HostUnreachable", "LiveContent", "PageHost", "PageInfo",
           "PageLimit", "PageLoadFailed", "PageLoadTimeout", "Posting", "URLRefused", "UnknownPage", "UrlPolicy",
           "decode_png", "find_chromium"]
