"""Atomic file writing shared by every writer in the package (USD stages, PNG, GIF, gesture
scripts): the file is written under a temporary name in its own folder, given the permissions of
a newly created file, and renamed into place, so a failed write never leaves a half-written file."""

from __future__ import annotations

import os
import tempfile
from typing import Callable


def check_folder(path) -> str:
    """``path`` as a string, after checking that its folder exists (ValueError naming both)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"path {path!r}: folder {folder!r} does not exist")
    return path


def atomic_write(path, write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` to write a temporary file beside ``path``, then rename it to ``path``."""
    path = os.fspath(path)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".tmp-",
                               suffix=os.path.splitext(path)[1])
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)  # mkstemp makes the file private: give it a new file's permissions
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)

    atomic_write(path, write)
