"""Silence what PyBullet's C code prints (its build banner, the EGL plugin's GL report).

They write straight to file descriptors 1 and 2, under any Python-level redirection, and
would break the CLI's one-line error messages and clutter the output.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


def _flush_c_stdio() -> None:
    """Flush the C library's stdio buffers: PyBullet's ``printf`` output sits there when
    stdout is a pipe (block-buffered) and would otherwise reach the restored fd later,
    at the next flush or at exit (seen on Debian 13 with pybullet built from source)."""
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def quiet_fds() -> Iterator[None]:
    """Send fds 1 and 2 to /dev/null for the duration of the block."""
    if os.environ.get("CAMPROJ_PYBULLET_VERBOSE"):
        yield
        return
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    _flush_c_stdio()
    saved = []
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        for fd in (1, 2):
            try:
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
            except OSError:
                pass
        yield
    finally:
        _flush_c_stdio()  # what was printed inside the block goes to /dev/null
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
