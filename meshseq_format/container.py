"""The file container: magic, version, chunk table with CRC-32s (spec "Container").

Layout (little-endian):

    magic        8 bytes  89 4D 53 51 0D 0A 1A 0A  ("\\x89MSQ\\r\\n\\x1a\\n")
    major, minor u8, u8   this implementation writes 1.0; it reads major 1, any minor
    flags        u16      0 (reserved)
    chunk_count  u32      1 .. MAX_CHUNKS
    chunk table  chunk_count x 28 bytes: type[4] flags:u32 offset:u64 length:u64 crc32:u32
    table_crc32  u32      CRC-32 of every byte before it
    payloads     chunk payloads, in table order, contiguous, the first right after table_crc32

Chunk flag bit 0 (REQUIRED): a decoder that does not know the chunk type must refuse
the stream; unknown chunks without it are skipped.  The container knows nothing of
what the chunks carry.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import NamedTuple

from .errors import CorruptStreamError, LimitExceededError, NotAStreamError, UnsupportedVersionError

MAGIC = b"\x89MSQ\r\n\x1a\n"
VERSION = (1, 0)
HEADER_SIZE = 16
ENTRY_SIZE = 28
MAX_CHUNKS = 1 << 20
FLAG_REQUIRED = 1


@dataclass(frozen=True)
class Chunk:
    type: bytes
    flags: int
    offset: int
    payload: memoryview

    @property
    def required(self) -> bool:
        return bool(self.flags & FLAG_REQUIRED)


class TableEntry(NamedTuple):
    """One entry of the chunk table: where a chunk's payload lies and its CRC-32."""

    type: bytes
    flags: int
    offset: int
    length: int
    crc: int

    @property
    def required(self) -> bool:
        return bool(self.flags & FLAG_REQUIRED)


def pack(chunks: list[tuple[bytes, int, bytes]], version: tuple[int, int] = VERSION) -> bytes:
    """A stream from (type, flags, payload) triples."""
    table_size = HEADER_SIZE + ENTRY_SIZE * len(chunks) + 4
    header = bytearray(MAGIC + struct.pack("<BBHI", version[0], version[1], 0, len(chunks)))
    offset = table_size
    for ctype, flags, payload in chunks:
        if len(ctype) != 4:
            raise ValueError("chunk types are four bytes")
        header += struct.pack("<4sIQQI", ctype, flags, offset, len(payload), zlib.crc32(payload))
        offset += len(payload)
    header += struct.pack("<I", zlib.crc32(header))
    return bytes(header) + b"".join(payload for _, _, payload in chunks)


def read_table(head: bytes, file_size: int) -> tuple[tuple[int, int], list[TableEntry]]:
    """Parse and check magic, version and chunk table from the file's first bytes.

    ``head`` must hold at least the whole table (see ``table_size``).  Returns the
    version and the table's entries, checked against ``file_size``.
    """
    if len(head) < HEADER_SIZE:
        if MAGIC.startswith(bytes(head[:8])) and len(head) > 0:
            raise CorruptStreamError(f"stream truncated inside its {HEADER_SIZE}-byte header")
        raise NotAStreamError("not a meshseq stream (missing magic bytes)")
    if bytes(head[:8]) != MAGIC:
        raise NotAStreamError("not a meshseq stream (missing magic bytes)")
    major, minor, _flags, count = struct.unpack_from("<BBHI", head, 8)
    if major != VERSION[0]:
        raise UnsupportedVersionError(
            f"stream version {major}.{minor} is not supported (this decoder reads {VERSION[0]}.x)")
    if count == 0:
        raise CorruptStreamError("chunk count is 0 (a stream holds at least the HEAD chunk)")
    if count > MAX_CHUNKS:
        raise LimitExceededError(f"chunk count {count} exceeds the limit of {MAX_CHUNKS}")
    size = table_size(count)
    if size > file_size:
        raise CorruptStreamError(f"stream truncated inside its chunk table ({file_size} of {size} bytes)")
    if len(head) < size:
        raise ValueError("read_table needs the whole table")
    (table_crc,) = struct.unpack_from("<I", head, size - 4)
    if zlib.crc32(bytes(head[:size - 4])) != table_crc:
        raise CorruptStreamError("chunk table checksum mismatch")
    entries = []
    expected = size
    for i in range(count):
        ctype, flags, offset, length, crc = struct.unpack_from("<4sIQQI", head, HEADER_SIZE + ENTRY_SIZE * i)
        if offset != expected:
            raise CorruptStreamError(f"chunk {i} ({ctype!r}) does not follow the previous one")
        if offset + length > file_size:
            raise CorruptStreamError(
                f"stream truncated: chunk {i} ({ctype!r}) ends at byte {offset + length} of {file_size}")
        entries.append(TableEntry(bytes(ctype), flags, offset, length, crc))
        expected = offset + length
    if expected != file_size:
        raise CorruptStreamError(f"{file_size - expected} bytes after the last chunk")
    return (major, minor), entries


def table_size(count: int) -> int:
    return HEADER_SIZE + ENTRY_SIZE * count + 4


def checked_payload(entry: TableEntry, data: bytes | memoryview) -> memoryview:
    """The payload bytes of a table entry, whose CRC-32 must match."""
    ctype, _flags, _offset, length, crc = entry
    payload = memoryview(data)
    if len(payload) != length:
        raise CorruptStreamError(f"chunk {ctype!r} truncated")
    if zlib.crc32(payload) != crc:
        raise CorruptStreamError(f"chunk {ctype!r} checksum mismatch")
    return payload


def unpack(data: bytes) -> tuple[tuple[int, int], list[Chunk]]:
    """Version and CRC-checked chunks of a whole in-memory stream."""
    view = memoryview(data)
    if len(view) >= HEADER_SIZE and bytes(view[:8]) == MAGIC:
        count = struct.unpack_from("<I", view, 12)[0]
        head = view[:min(len(view), table_size(min(count, MAX_CHUNKS)))]
    else:
        head = view[:HEADER_SIZE]
    version, entries = read_table(head, len(view))
    chunks = [Chunk(e[0], e[1], e[2], checked_payload(e, view[e[2]:e[2] + e[3]])) for e in entries]
    return version, chunks
