"""Little-endian fields and LEB128 varints, with bounds-checked reading (spec "Conventions"),
and atomic file writes."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import stat
import struct
import uuid
from collections.abc import Callable
from typing import BinaryIO

from .errors import CorruptStreamError, InputFormatError, LimitExceededError

MAX_VARINT_BYTES = 10


class ByteWriter:
    def __init__(self) -> None:
        self._buf = bytearray()

    def u8(self, value: int) -> None:
        self._buf += struct.pack("<B", value)

    def f64(self, value: float) -> None:
        self._buf += struct.pack("<d", value)

    def varuint(self, value: int) -> None:
        if value < 0:
            raise ValueError("varuint of a negative number")
        while True:
            byte = value & 0x7F
            value >>= 7
            if value:
                self._buf.append(byte | 0x80)
            else:
                self._buf.append(byte)
                return

    def svarint(self, value: int) -> None:
        """Zig-zag mapped signed varint: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ..."""
        self.varuint((value << 1) if value >= 0 else ((-value << 1) - 1))

    def raw(self, data: bytes) -> None:
        self._buf += data

    def getvalue(self) -> bytes:
        return bytes(self._buf)


class ByteReader:
    """Reads fields from ``data``; running past its end raises CorruptStreamError naming ``what``."""

    def __init__(self, data: bytes | memoryview, what: str) -> None:
        self._data = memoryview(data)
        self._pos = 0
        self.what = what

    @property
    def remaining(self) -> int:
        return len(self._data) - self._pos

    @property
    def position(self) -> int:
        return self._pos

    def take(self, n: int) -> memoryview:
        if n < 0 or n > self.remaining:
            raise CorruptStreamError(f"{self.what}: truncated (needs {n} more bytes, {self.remaining} left)")
        view = self._data[self._pos:self._pos + n]
        self._pos += n
        return view

    def _unpack(self, fmt: str, size: int):
        return struct.unpack(fmt, self.take(size))[0]

    def u8(self) -> int:
        return self._unpack("<B", 1)

    def f64(self) -> float:
        return self._unpack("<d", 8)

    def varuint(self, limit: int = (1 << 63) - 1, name: str = "value") -> int:
        """A varint no larger than ``limit`` (else CorruptStreamError naming ``name``)."""
        value = 0
        for i in range(MAX_VARINT_BYTES):
            byte = self.u8()
            value |= (byte & 0x7F) << (7 * i)
            if not byte & 0x80:
                if value > limit:
                    raise CorruptStreamError(f"{self.what}: {name} {value} exceeds its limit {limit}")
                return value
        raise CorruptStreamError(f"{self.what}: varint longer than {MAX_VARINT_BYTES} bytes")

    def svarint(self, limit: int = (1 << 62), name: str = "value") -> int:
        z = self.varuint(2 * limit, name)
        return (z >> 1) if not z & 1 else -((z + 1) >> 1)

    def rest(self) -> memoryview:
        return self.take(self.remaining)

    def expect_end(self) -> None:
        if self.remaining:
            raise CorruptStreamError(f"{self.what}: {self.remaining} unexpected trailing bytes")


_STAGING_HEX = 12


def check_replaceable(path: str | os.PathLike) -> None:
    """Refuse (``FileExistsError`` naming ``path``) to replace anything at ``path`` that is
    not a regular file: a device, a FIFO, a socket, a directory or a symbolic link (which
    may point at one, e.g. ``/proc/self/fd/1``)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        kind = ("a symbolic link" if stat.S_ISLNK(mode) else "a directory" if stat.S_ISDIR(mode)
                else "a device, FIFO or socket")
        raise FileExistsError(errno.EEXIST, f"exists and is {kind}, not a regular file; refusing to replace it",
                              os.fspath(path))


def probe_writable(directory: str | os.PathLike, target: str | os.PathLike) -> None:
    """Check, by creating and removing an empty file, that ``directory`` takes new files;
    the error (an ``OSError``) names ``target``, the path the caller asked for."""
    name = os.path.basename(os.path.abspath(target))
    probe = os.path.join(directory, f".{name}.{uuid.uuid4().hex[:_STAGING_HEX]}.tmp")
    try:
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except OSError as err:
        raise OSError(err.errno, f"cannot write here ({err.strerror})", os.fspath(target)) from None
    os.unlink(probe)


def write_atomically(path: str | os.PathLike, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` (bytes, or a function that writes to the open binary file) to
    ``path`` through a temporary file in the same directory that replaces the target
    only when complete and flushed to disk (a failure, Ctrl-C or a crash leaves no
    partial file; a ``kill -9`` at most a hidden ``.NAME.<hex>.tmp``, see
    ``stale_staging_files``).  Only a regular file is replaced (``check_replaceable``);
    errors name ``path``.  The file gets the usual permissions (umask), unlike a
    ``mkstemp`` file's 0600.  The project's one routine for writing a file."""
    check_replaceable(path)
    directory, base = os.path.split(os.path.abspath(path))
    staging = os.path.join(directory, f".{base}.{uuid.uuid4().hex[:_STAGING_HEX]}.tmp")
    try:
        try:
            f = open(staging, "xb")
        except OSError as err:
            raise OSError(err.errno, f"cannot write here ({err.strerror})", os.fspath(path)) from None
        with f:
            if callable(data):
                data(f)
            else:
                f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(staging, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(staging)
        raise


def open_regular_file(path: str | os.PathLike, what: str | None = None) -> BinaryIO:
    """``path`` opened for binary reading; a FIFO, a device or a directory is refused
    (``InputFormatError``, starting with ``what``, default the path) without blocking on it."""
    label = os.fspath(path) if what is None else what
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise InputFormatError(f"{label}: cannot read ({err.strerror or err})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file (a FIFO, device or socket)"
        raise InputFormatError(f"{label}: {kind}; refused")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def read_file(path: str | os.PathLike, max_bytes: int, what: str | None = None, *, prefix: bool = False) -> bytes:
    """The bytes of the regular file ``path`` (``open_regular_file``), never more than
    ``max_bytes``: a longer file raises ``LimitExceededError`` unless ``prefix``, which
    reads just its first ``max_bytes`` bytes."""
    label = os.fspath(path) if what is None else what
    with open_regular_file(path, what) as f:
        size = os.fstat(f.fileno()).st_size
        if size > max_bytes and not prefix:
            raise LimitExceededError(f"{label}: {size:,} bytes, more than the limit of {max_bytes:,} "
                                     f"(raise Limits.max_input_bytes for trusted data)")
        try:
            # reads what fstat announced (read(n) allocates n up front), plus one byte to
            # tell a file that grew meanwhile
            data = f.read(min(size, max_bytes) + (0 if prefix and size >= max_bytes else 1))
        except OSError as err:
            raise InputFormatError(f"{label}: cannot read ({err.strerror or err})") from None
    if len(data) > max_bytes:
        raise LimitExceededError(f"{label}: more than the limit of {max_bytes:,} bytes (it grew while read)")
    return data
def stale_staging_files(path: str | os.PathLike) -> list[str]:
    """The temporary files that ``write_atomically(path, ...)`` calls killed before
    they finished left beside ``path``."""
    directory, base = os.path.split(os.path.abspath(path))
    pattern = re.compile(rf"\.{re.escape(base)}\.[0-9a-f]{{{_STAGING_HEX}}}\.tmp")
    with contextlib.suppress(FileNotFoundError):
        return sorted(os.path.join(directory, name) for name in os.listdir(directory) if pattern.fullmatch(name))
    return []
