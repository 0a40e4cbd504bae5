"""Principal component analysis of the trajectory matrix (Alexa and Mueller 2000).

On meshseq's grid, frame t's coordinates form row t of the T x 3V matrix X.  With the
mean shape m (rounded to the grid) subtracted, the SVD X - m = U S V^T gives k basis
shapes (rows of V^T, unit length) and per-frame coefficients A = U S (grid units); k is
the rate knob.  Quantisation, set by ``precision`` p (grid steps):

- coefficients with step p, which adds at most p / sqrt(12) RMS per coordinate (the
  basis' columns have length <= 1);
- basis row i with step p / (sqrt(k) max_t |A_ti|), which adds at most the same again.

The decoder rounds m + A~ B~ back onto the grid.  Mean, basis and coefficients are
stored as the narrowest integer type that holds them and compressed with zstandard
level 19; the connectivity with meshseq's coder.  Full rank (k >= rank of X - m) is
lossless on the grid once p is small enough that the two quantisation errors stay below
half a step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.errors import InvalidOptionsError
from meshseq_format.model import MeshSequence

from .common import grid_positions, read_connectivity, read_header, write_connectivity, write_header

_INT_TYPES = (np.dtype("<i1"), np.dtype("<i2"), np.dtype("<i4"), np.dtype("<i8"))


@dataclass(frozen=True)
class PcaOptions:
    """bits: grid bits (as meshseq's); k: basis shapes kept (clipped to the rank);
    precision: quantisation step of the coefficients, in grid steps (> 0)."""

    bits: int = 12
    k: int = 16
    precision: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.k, int) or self.k < 1:
            raise InvalidOptionsError(f"k must be a positive integer, got {self.k!r}")
        if not (math.isfinite(self.precision) and self.precision > 0):
            raise InvalidOptionsError(f"precision must be a positive number, got {self.precision!r}")


def _put_ints(w: ByteWriter, values: np.ndarray) -> None:
    dtype = next(t for t in _INT_TYPES if values.size == 0 or
                 (values.min() >= np.iinfo(t).min and values.max() <= np.iinfo(t).max))
    w.u8(dtype.itemsize)
    w.raw(values.astype(dtype).tobytes())


def _get_ints(r: ByteReader, count: int) -> np.ndarray:
    dtype = np.dtype(f"<i{r.u8()}")
    return np.frombuffer(r.take(count * dtype.itemsize), dtype).astype(np.int64)


def _decompose(seq: MeshSequence, bits: int):
    """Grid, rounded mean shape, SVD of the centred trajectory matrix, and its rank."""
    grid, q = grid_positions(seq, bits)
    x = q.reshape(seq.n_frames, -1).astype(np.float64)
    mean = np.floor(x.mean(axis=0) + 0.5)
    u, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    rank = int(np.count_nonzero(s > s[0] * 1e-12)) if s.size and s[0] > 0 else 0
    return grid, mean, u, s, vt, rank


def rank(seq: MeshSequence, bits: int) -> int:
    """Rank of the centred trajectory matrix on the grid: no k above it changes the stream."""
    return _decompose(seq, bits)[-1]


def encode(seq: MeshSequence, options: PcaOptions) -> bytes:
    import zstandard

    grid, mean, u, s, vt, rank_ = _decompose(seq, options.bits)
    k = min(options.k, rank_)
    coefficients = u[:, :k] * s[:k]
    peak = np.abs(coefficients).max(axis=0) if k else np.zeros(0)
    basis_step = options.precision / (math.sqrt(max(k, 1)) * np.maximum(peak, 1e-300))

    body = ByteWriter()
    body.varuint(k)
    body.f64(options.precision)
    for step in basis_step:
        body.f64(float(step))
    _put_ints(body, mean.astype(np.int64))
    _put_ints(body, np.floor(vt[:k] / basis_step[:, None] + 0.5).astype(np.int64))
    _put_ints(body, np.floor(coefficients / options.precision + 0.5).astype(np.int64))

    w = ByteWriter()
    write_header(w, seq, grid)
    write_connectivity(w, seq)
    w.raw(zstandard.ZstdCompressor(level=19).compress(body.getvalue()))
    return w.getvalue()


def decode(data: bytes) -> MeshSequence:
    import zstandard

    r = ByteReader(data, "PCA stream")
    n_frames, n_vertices, n_faces, grid = read_header(r)
    connectivity = read_connectivity(r, n_vertices, n_faces)
    body = ByteReader(zstandard.ZstdDecompressor().decompress(bytes(r.take(r.remaining))), "PCA body")
    k = body.varuint()
    precision = body.f64()
    basis_step = np.array([body.f64() for _ in range(k)])
    width = 3 * n_vertices
    mean = _get_ints(body, width).astype(np.float64)
    basis = _get_ints(body, k * width).reshape(k, width) * basis_step[:, None]
    coefficients = _get_ints(body, n_frames * k).reshape(n_frames, k) * precision
    q = np.floor(mean + coefficients @ basis + 0.5).astype(np.int64)
    return MeshSequence(grid.dequantize(q.reshape(n_frames, n_vertices, 3)), connectivity.faces)
