"""Atomic output: a file appears at its path complete, or not at all.

``replace_atomically(path)`` yields a binary handle to a temporary file beside the
target (same directory, so the final rename never crosses file systems); on success
it is flushed and renamed over ``path``, on any exception it is removed.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from typing import BinaryIO


@contextlib.contextmanager
def replace_atomically(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Write ``path`` through a temporary sibling that replaces it only when complete."""
    target = os.fspath(path)
    directory, base = os.path.split(target)
    staging = os.path.join(directory, f".{base}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with open(staging, "xb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(staging, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(staging)
        raise
