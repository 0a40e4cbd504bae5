"""Little-endian fields and LEB128 varints, with bounds-checked reading (spec "Conventions"),
and atomic file writes."""

from __future__ import annotations

import contextlib
import os
import re
import struct
import uuid
from collections.abc import Callable
from typing import BinaryIO

from .errors import CorruptStreamError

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


def write_atomically(path: str | os.PathLike, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` (bytes, or a function that writes to the open binary file) to
    ``path`` through a temporary file in the same directory that replaces the target
    only when complete and flushed to disk (a failure or a crash leaves no partial
    file).  The file gets the usual permissions (umask), unlike a ``mkstemp`` file's
    0600.  The project's one routine for writing a file."""
    directory, base = os.path.split(os.path.abspath(path))
    staging = os.path.join(directory, f".{base}.{uuid.uuid4().hex[:_STAGING_HEX]}.tmp")
    try:
        with open(staging, "xb") as f:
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


def stale_staging_files(path: str | os.PathLike) -> list[str]:
    """The temporary files that ``write_atomically(path, ...)`` calls killed before
    they finished left beside ``path``."""
    directory, base = os.path.split(os.path.abspath(path))
    pattern = re.compile(rf"\.{re.escape(base)}\.[0-9a-f]{{{_STAGING_HEX}}}\.tmp")
    with contextlib.suppress(FileNotFoundError):
        return sorted(os.path.join(directory, name) for name in os.listdir(directory) if pattern.fullmatch(name))
    return []
