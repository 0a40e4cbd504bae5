"""The canonical byte layout of a decoded stream, and its SHA-256 hashes.

Defined in ``conformance/README.md`` ("Canonical layout"); used by the case generator,
the runner and external decoders.  Depends on numpy only, so a decoder written from
the spec can use it without touching ``meshseq_format``.

    header     3 x u32      n_frames T, n_vertices V, n_faces F
    grid       T*V*3 x i32  integer grid coordinates, frame-major, then vertex index, then x, y, z
    positions  T*V*3 x f32  the float32 positions, same order
    faces      F*3 x u32    the faces in output order, each (a, b, c)

All little-endian.  The hashes of a case are over the grid, positions and faces blocks
separately (without the header).
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

import numpy as np

HEADER = struct.Struct("<III")


class LayoutError(ValueError):
    """A file does not hold the canonical layout."""


@dataclass(frozen=True)
class Decoded:
    """One decoded stream as the three canonical blocks (bytes)."""

    n_frames: int
    n_vertices: int
    n_faces: int
    grid: bytes
    positions: bytes
    faces: bytes

    @classmethod
    def from_arrays(cls, grid, positions, faces) -> Decoded:
        """From a (T, V, 3) integer grid, (T, V, 3) float32 positions and (F, 3) faces."""
        g = np.asarray(grid, dtype=np.int64)
        p = np.asarray(positions)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if g.ndim != 3 or g.shape[2] != 3 or p.shape != g.shape or p.dtype != np.float32:
            raise LayoutError(f"grid {g.shape} and float32 positions {p.shape} {p.dtype} must be (T, V, 3)")
        return cls(g.shape[0], g.shape[1], len(f), g.astype("<i4").tobytes(), p.astype("<f4").tobytes(),
                   f.astype("<u4").tobytes())

    def to_bytes(self) -> bytes:
        return HEADER.pack(self.n_frames, self.n_vertices, self.n_faces) + self.grid + self.positions + self.faces

    @classmethod
    def from_bytes(cls, data: bytes) -> Decoded:
        if len(data) < HEADER.size:
            raise LayoutError(f"{len(data)} bytes: shorter than the 12-byte header")
        t, v, f = HEADER.unpack_from(data)
        n = 4 * 3 * t * v
        if len(data) != HEADER.size + 2 * n + 12 * f:
            raise LayoutError(f"{len(data)} bytes, but T={t}, V={v}, F={f} need {HEADER.size + 2 * n + 12 * f}")
        body = data[HEADER.size:]
        return cls(t, v, f, body[:n], body[n:2 * n], body[2 * n:])

    def hashes(self) -> dict[str, str]:
        """SHA-256 (hex) of the grid, positions and faces blocks."""
        return {"grid_sha256": sha256(self.grid), "positions_sha256": sha256(self.positions),
                "faces_sha256": sha256(self.faces)}


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def from_reference(result: dict) -> Decoded:
    """The canonical blocks of a ``conformance.reference.decode`` result."""
    frames = result["grid_frames"]
    n_vertices = result["header"]["n_vertices"]
    grid = np.array(frames, dtype=np.int64).reshape(len(frames), n_vertices, 3)
    positions = np.array(result["float_frames"], dtype=np.float32).reshape(grid.shape)
    return Decoded.from_arrays(grid, positions, result["faces"])
