"""General-purpose compressors on quantised temporal deltas.

The payload is the ``common`` header, the faces as int32, frame 0's int32 grid
coordinates and then the int32 frame-to-frame deltas; the whole payload goes through
xz (``lzma`` preset 9) or zstandard (level 19).  Decoding is a cumulative sum.
"""

from __future__ import annotations

import lzma
from collections.abc import Callable

import numpy as np

from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.model import MeshSequence

from .common import grid_positions, read_header, write_header

Compressor = tuple[Callable[[bytes], bytes], Callable[[bytes], bytes]]


def compressors() -> dict[str, Compressor]:
    """Available general-purpose compressors by name: "xz", and "zstd" when installed."""
    out: dict[str, Compressor] = {"xz": (lambda b: lzma.compress(b, preset=9), lzma.decompress)}
    try:
        import zstandard
    except ImportError:
        return out
    out["zstd"] = (zstandard.ZstdCompressor(level=19).compress, zstandard.ZstdDecompressor().decompress)
    return out


def payload(seq: MeshSequence, bits: int) -> bytes:
    """Header, int32 faces, frame 0 and the frame-to-frame deltas of the grid coordinates."""
    grid, q = grid_positions(seq, bits)
    w = ByteWriter()
    write_header(w, seq, grid)
    w.raw(seq.faces.astype(np.int32).tobytes())
    w.raw(np.concatenate([q[:1], np.diff(q, axis=0)]).astype(np.int32).tobytes())
    return w.getvalue()


def from_payload(data: bytes) -> MeshSequence:
    r = ByteReader(data, "delta payload")
    n_frames, n_vertices, n_faces, grid = read_header(r)
    faces = np.frombuffer(r.take(12 * n_faces), np.int32).reshape(-1, 3)
    deltas = np.frombuffer(r.take(12 * n_vertices * n_frames), np.int32).reshape(n_frames, n_vertices, 3)
    return MeshSequence(grid.dequantize(np.cumsum(deltas, axis=0, dtype=np.int64)), faces)


def encode(seq: MeshSequence, bits: int, compressor: str) -> bytes:
    return compressors()[compressor][0](payload(seq, bits))


def decode(data: bytes, compressor: str) -> MeshSequence:
    return from_payload(compressors()[compressor][1](data))
