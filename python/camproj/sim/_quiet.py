"""Silence what PyBullet's C code prints (its build banner, the EGL plugin's GL report).

They write straight to file descriptors 1 and 2, under any Python-level redirection, and
would break the CLI's one-line error messages and clutter the output.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_fds() -> Iterator[None]:
    """Send fds 1 and 2 to /dev/null for the duration of the block."""
    if os.environ.get("CAMPROJ_PYBULLET_VERBOSE"):
        yield
        return
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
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
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
