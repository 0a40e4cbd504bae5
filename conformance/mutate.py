"""Mutations of valid streams, for the fuzz harness and the hypothesis test.

``mutate(data, rng, pool)`` applies one to three mutations drawn with ``rng`` (a
``random.Random``, or hypothesis's ``st.randoms()``).  Most of them rebuild the
container with recomputed lengths, offsets and CRCs, so the damage gets past the
checksums into the chunk parsers, the connectivity and the range-coded residuals.
"""

from __future__ import annotations

import random
import struct
import zlib

from meshseq_format import container
from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.errors import MeshseqError

#: Values that sit on the edges of the fields' ranges (counts, lengths, varints).
INTERESTING = (0, 1, 2, 3, 4, 7, 8, 9, 15, 16, 17, 63, 64, 127, 128, 255, 256, 4095, 4096, 65535, 65536,
               (1 << 20) + 1, (1 << 24) - 1, 1 << 24, (1 << 24) + 1, 1 << 26, (1 << 26) + 1, 1 << 27,
               (1 << 27) + 1, (1 << 31) - 1, 1 << 31, (1 << 32) - 1, 1 << 32, (1 << 63) - 1, (1 << 64) - 1)


def _chunks(data: bytes) -> tuple[tuple[int, int], list[tuple[bytes, int, bytes]]] | None:
    try:
        version, chunks = container.unpack(data)
    except MeshseqError:
        return None
    return version, [(c.type, c.flags, bytes(c.payload)) for c in chunks]


def _edit_bytes(b: bytes, rng: random.Random) -> bytes:
    """One byte-level edit of ``b``: flip, set, insert, delete, duplicate, cut or extend."""
    out = bytearray(b)
    op = rng.randrange(8)
    pos = rng.randrange(len(out) + 1)
    if op == 0 and out:
        out[min(pos, len(out) - 1)] ^= 1 << rng.randrange(8)
    elif op == 1 and out:
        out[min(pos, len(out) - 1)] = rng.choice((0, 0xFF, 0x7F, 0x80, 0x01, rng.randrange(256)))
    elif op == 2:
        out[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
    elif op == 3:
        del out[pos:pos + rng.randrange(1, 17)]
    elif op == 4:
        n = rng.randrange(1, 33)
        out[pos:pos] = out[max(0, pos - n):pos]
    elif op == 5:
        del out[pos:]
    elif op == 6:
        out += bytes(rng.choice((0, 0xFF, rng.randrange(256))) for _ in range(rng.randrange(1, 65)))
    else:
        w = ByteWriter()
        w.varuint(rng.choice(INTERESTING))
        out[pos:pos + rng.randrange(0, 4)] = w.getvalue()
    return bytes(out)


def _head_counts(payload: bytes, rng: random.Random) -> bytes:
    """HEAD with one of its three leading counts set to an edge value."""
    try:
        r = ByteReader(payload, "HEAD")
        counts = [r.varuint(), r.varuint(), r.varuint()]
    except MeshseqError:
        return payload
    counts[rng.randrange(3)] = rng.choice(INTERESTING)
    w = ByteWriter()
    for c in counts:
        w.varuint(c)
    return w.getvalue() + bytes(r.rest())


def _raw(data: bytes, rng: random.Random, pool: list[bytes]) -> bytes:
    """Mutations of the raw bytes (the CRCs catch nearly all of them)."""
    op = rng.randrange(4)
    if op == 0:
        out = bytearray(data)
        for _ in range(rng.randrange(1, 5)):
            if out:
                out[rng.randrange(len(out))] ^= 1 << rng.randrange(8)
        return bytes(out)
    if op == 1:
        return data[:rng.randrange(len(data) + 1)]
    if op == 2:
        other = rng.choice(pool)
        return data[:rng.randrange(len(data) + 1)] + other[rng.randrange(len(other) + 1):]
    return _edit_bytes(data, rng)


def _table(data: bytes, rng: random.Random) -> bytes:
    """A chunk table field (or the header's version/count) changed, table CRC recomputed."""
    if len(data) < container.HEADER_SIZE:
        return data
    count = struct.unpack_from("<I", data, 12)[0]
    end = container.table_size(count) - 4
    if end + 4 > len(data):
        return data
    out = bytearray(data)
    field = rng.randrange(5 if count else 2)
    if field == 0:
        out[8 + rng.randrange(4)] = rng.randrange(256)
    elif field == 1:
        struct.pack_into("<I", out, 12, rng.choice(INTERESTING) & 0xFFFFFFFF)
    else:
        entry = container.HEADER_SIZE + container.ENTRY_SIZE * rng.randrange(count)
        where, fmt = ((entry + 4, "<I"), (entry + 8, "<Q"), (entry + 16, "<Q"))[field - 2]
        old = struct.unpack_from(fmt, out, where)[0]
        new = rng.choice((old + rng.randrange(-8, 9), rng.choice(INTERESTING), old ^ (1 << rng.randrange(8))))
        struct.pack_into(fmt, out, where, new % (1 << (8 * struct.calcsize(fmt))))
    struct.pack_into("<I", out, end, zlib.crc32(bytes(out[:end])))
    return bytes(out)


def _chunked(data: bytes, rng: random.Random, pool: list[bytes]) -> bytes:
    """A chunk-level mutation, container rebuilt with fresh lengths, offsets and CRCs."""
    parsed = _chunks(data)
    if parsed is None:
        return _raw(data, rng, pool)
    version, chunks = parsed
    i = rng.randrange(len(chunks))
    ctype, flags, payload = chunks[i]
    op = rng.randrange(10)
    if op <= 4:
        chunks[i] = (ctype, flags, _edit_bytes(payload, rng))
    elif op == 5:
        chunks[i] = (ctype, flags, _head_counts(payload, rng) if ctype == b"HEAD" else _edit_bytes(payload, rng))
    elif op == 6:
        donor = _chunks(rng.choice(pool))
        same = [c for c in donor[1] if c[0] == ctype] if donor else []
        if same:
            chunks[i] = rng.choice(same)
    elif op == 7:
        del chunks[i]
    elif op == 8:
        chunks.insert(rng.randrange(len(chunks) + 1), chunks[i])
    else:
        j = rng.randrange(len(chunks))
        chunks[i], chunks[j] = chunks[j], chunks[i]
    if not chunks:
        return b""
    return container.pack(chunks, version)


#: Where a chunk's leading varints start (PRED's after its u8 weight_bits).
_VARINTS_FROM = {b"HEAD": 0, b"PRED": 1, b"FIDX": 0, b"SEGM": 0, b"TOOL": 0}


def _varint_starts(payload: bytes, offset: int, most: int = 8) -> list[int]:
    """Start positions of up to ``most`` consecutive varints from ``offset``."""
    starts, pos = [], offset
    while pos < len(payload) and len(starts) < most:
        starts.append(pos)
        while pos < len(payload) and payload[pos] & 0x80 and pos - starts[-1] < 10:
            pos += 1
        pos += 1
    return starts


def _varint_form(value: int, rng: random.Random) -> bytes:
    """``value`` as a varint: shortest, overlong (zero groups appended), or cut short."""
    w = ByteWriter()
    w.varuint(value)
    shortest = w.getvalue()
    form = rng.randrange(4)
    if form == 0 or value >= 1 << 63:
        return shortest
    if form == 1:          # overlong, up to 10 bytes, or 11 (one byte too many)
        n = rng.choice((len(shortest) + 1, 10, 11))
        groups = [(value >> (7 * i)) & 0x7F for i in range(n)]
        return bytes(g | 0x80 for g in groups[:-1]) + bytes(groups[-1:])
    if form == 2:          # the continuation bit left on the last byte
        return shortest[:-1] + bytes([shortest[-1] | 0x80])
    return shortest


def _varint(chunks: list[tuple[bytes, int, bytes]], rng: random.Random) -> None:
    """One leading varint of a HEAD, PRED, FIDX, SEGM or TOOL rewritten: its value moved
    by one, set to an edge value (up to and beyond 2^64), or written in another form."""
    where = [i for i, c in enumerate(chunks) if c[0] in _VARINTS_FROM]
    if not where:
        return
    i = rng.choice(where)
    ctype, flags, payload = chunks[i]
    starts = _varint_starts(payload, _VARINTS_FROM[ctype])
    if not starts:
        return
    start = rng.choice(starts)
    end = start
    while end < len(payload) and payload[end] & 0x80 and end - start < 10:
        end += 1
    end = min(end + 1, len(payload))
    old = sum((b & 0x7F) << (7 * k) for k, b in enumerate(payload[start:end]))
    value = rng.choice((old, old - 1, old + 1, 0, rng.choice(INTERESTING), (1 << 64) + old, (1 << 70) - 1))
    chunks[i] = (ctype, flags, payload[:start] + _varint_form(max(value, 0), rng) + payload[end:])


def _boundary(chunks: list[tuple[bytes, int, bytes]], rng: random.Random) -> None:
    """A chunk boundary moved by 1 to 4 bytes (bytes handed to the neighbouring chunk),
    or a payload's last 1 to 4 bytes dropped (where the range decoder's last reads are)."""
    k = rng.randrange(1, 5)
    i = rng.randrange(len(chunks))
    if rng.random() < 0.4 or len(chunks) < 2:
        ctype, flags, payload = chunks[i]
        chunks[i] = (ctype, flags, payload[:max(len(payload) - k, 0)])
        return
    i = min(i, len(chunks) - 2)
    (ta, fa, pa), (tb, fb, pb) = chunks[i], chunks[i + 1]
    if rng.random() < 0.5:
        chunks[i], chunks[i + 1] = (ta, fa, pa[:len(pa) - k]), (tb, fb, pa[len(pa) - k:] + pb)
    else:
        chunks[i], chunks[i + 1] = (ta, fa, pa + pb[:k]), (tb, fb, pb[k:])


def _labels(chunks: list[tuple[bytes, int, bytes]], rng: random.Random) -> None:
    """A chunk's flags (REQUIRED toggled, reserved bits set) or type bytes (case, a byte
    above 0x7F, another known type) changed."""
    i = rng.randrange(len(chunks))
    ctype, flags, payload = chunks[i]
    op = rng.randrange(4)
    if op == 0:
        flags ^= 1
    elif op == 1:
        flags |= rng.choice((2, 1 << 31, 0xFFFFFFFE))
    elif op == 2:
        ctype = bytes(b ^ 0x20 if rng.random() < 0.5 else b | 0x80 for b in ctype)
    else:
        ctype = rng.choice((b"HEAD", b"CONN", b"PRED", b"FIDX", b"META", b"SEGM", b"TOOL"))
    chunks[i] = (ctype, flags, payload)


def _biased(data: bytes, rng: random.Random, pool: list[bytes]) -> bytes:
    """The container, varint and chunk-boundary mutations, container rebuilt with fresh
    lengths, offsets and CRCs (the header's reserved flags and minor version varied too)."""
    parsed = _chunks(data)
    if parsed is None:
        return _raw(data, rng, pool)
    version, chunks = parsed
    rng.choice((_varint, _varint, _boundary, _labels))(chunks, rng)
    out = bytearray(container.pack(chunks, (version[0], rng.choice((version[1], version[1], 0, 1, 255)))))
    if rng.random() < 0.1:
        struct.pack_into("<H", out, 10, rng.randrange(1 << 16))
        end = container.table_size(len(chunks)) - 4
        struct.pack_into("<I", out, end, zlib.crc32(bytes(out[:end])))
    return bytes(out)


def mutate(data: bytes, rng: random.Random, pool: list[bytes]) -> bytes:
    """One to three mutations of ``data``; ``pool`` supplies splice and transplant donors.
    Half of them aim at the container, the varints and the chunk boundaries."""
    for _ in range(rng.randrange(1, 4)):
        kind = rng.random()
        if kind < 0.35:
            data = _chunked(data, rng, pool)
        elif kind < 0.45:
            data = _table(data, rng)
        elif kind < 0.5:
            data = _raw(data, rng, pool)
        else:
            data = _biased(data, rng, pool)
    return data
