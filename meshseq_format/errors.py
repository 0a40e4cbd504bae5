"""The one exception hierarchy of meshseq.

Every failure the library reports on purpose is a ``MeshseqError``; callers (and the
command line) catch that one class.  The subclasses say what kind of problem it was.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


def quoted(text: str, limit: int = 120) -> str:
    """``text`` from an input file, for a message: quoted with control characters escaped
    (as Python's ``repr``), cut after ``limit`` characters."""
    return repr(text[:limit]) + ("..." if len(text) > limit else "")


class MeshseqError(Exception):
    """Base class of every error meshseq raises on purpose."""


class InvalidSequenceError(MeshseqError, ValueError):
    """A ``MeshSequence`` (or the data it is built from) is malformed."""


class InvalidOptionsError(MeshseqError, ValueError):
    """Encoder options are out of range or contradict each other."""


class InputFormatError(MeshseqError):
    """An interchange file (npz, OBJ, glTF, ...) cannot be read as a mesh sequence."""


class StreamError(MeshseqError):
    """A ``.msq`` stream cannot be decoded."""


class NotAStreamError(StreamError):
    """The data does not start with the meshseq magic bytes."""


class UnsupportedVersionError(StreamError):
    """The stream's major version (or a required chunk) is unknown to this decoder."""


class CorruptStreamError(StreamError):
    """A checksum mismatch, truncation or an impossible value inside the stream."""


class LimitExceededError(StreamError):
    """The stream asks for more than the documented decoder limits allow."""


class EncodingError(MeshseqError):
    """Valid input that the encoder cannot represent (e.g. coordinates beyond the grid)."""


class UnavailableError(MeshseqError):
    """An optional dependency or facility is missing: matplotlib for pictures, open3d
    or a display for the interactive viewer."""


@contextlib.contextmanager
def errors_named(source: str) -> Iterator[None]:
    """Prefix a ``StreamError`` raised inside with ``source`` (once)."""
    try:
        yield
    except StreamError as exc:
        if str(exc).startswith(source):
            raise
        raise type(exc)(f"{source}: {exc}") from exc
