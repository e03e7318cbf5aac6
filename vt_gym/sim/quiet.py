"""Silence Bullet's C-level printf output (``argv[0]=``, ``Nodes: ...``) that would garble progress bars."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null for the duration (Python's own sys.stdout is flushed first)."""
    fd = 1
    try:
        sys.stdout.flush()
        saved = os.dup(fd)
    except (AttributeError, OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).fflush(None)  # C stdio buffers the text; flush it while fd 1 still goes nowhere
        os.dup2(saved, fd)
        os.close(saved)
