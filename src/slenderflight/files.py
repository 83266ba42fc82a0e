"""Reading an input file the user names (a case file, a motor file) as a regular file only.

A directory, FIFO, device or socket is refused before anything is read from it: a FIFO is
never opened for a blocking read, a device such as ``/dev/zero`` never read without end.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable


def file_kind(mode: int) -> str:
    """What a file that is not regular is, for an error message."""
    for test, kind in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return "not a plain file"


def read_regular(path, limit: int, limit_note: str, fail: Callable[[str], Exception]) -> bytes:
    """The bytes of ``path``, a regular file of at most ``limit`` bytes; anything else
    raises ``fail(reason)`` (``limit_note`` says the limit, as ``"case files are limited to
    1 MiB"``) without reading from it."""
    try:
        info = os.stat(path)
    except ValueError:  # an embedded NUL
        raise fail("the path contains a NUL character") from None
    except OSError as err:
        raise fail(err.strerror or str(err)) from None
    except TypeError:
        raise fail("the path is not a string") from None
    if not stat.S_ISREG(info.st_mode):
        raise fail(f"not a regular file ({file_kind(info.st_mode)})")
    if info.st_size > limit:
        raise fail(f"{info.st_size} bytes; {limit_note}")
    try:
        # O_NONBLOCK: should the path have become a FIFO since the stat, open() returns at
        # once instead of waiting for a writer, and the fstat below refuses it
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
        fd = os.open(path, flags)
    except OSError as err:
        raise fail(err.strerror or str(err)) from None
    with os.fdopen(fd, "rb") as handle:
        mode = os.fstat(handle.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise fail(f"not a regular file ({file_kind(mode)})")
        try:
            raw = handle.read(limit + 1)
        except OSError as err:
            raise fail(err.strerror or str(err)) from None
    if len(raw) > limit:
        raise fail(f"more than {limit} bytes; {limit_note}")
    return raw
