"""Uniform quantisation grid (spec "Quantisation").

The grid is fixed by frame 0: ``origin`` is its per-axis minimum and ``step`` spans its
largest extent with ``2**bits - 1`` steps.  Later frames may leave frame 0's box; their
grid coordinates only have to stay within ``COORD_LIMIT``.  Dequantisation, the one
floating-point operation of decoding, is ``float32(origin + q * step)`` in binary64.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import EncodingError
from .kernels import njit

if TYPE_CHECKING:
    import numpy as np

# numpy is imported by the methods that take arrays, not above: a stream's header (the
# grid) is read without numpy (meshseq info).
COORD_LIMIT = 1 << 30
FLOAT32_MAX = struct.unpack("<f", b"\xff\xff\x7f\x7f")[0]   # the largest finite binary32


@dataclass(frozen=True)
class Grid:
    """origin (3,) float64, step float64 > 0, bits N_s."""

    origin: tuple[float, float, float]
    step: float
    bits: int

    @classmethod
    def for_frame(cls, frame0: np.ndarray, bits: int) -> Grid:
        import numpy as np

        lo = frame0.astype(np.float64).min(axis=0)
        extent = float((frame0.astype(np.float64).max(axis=0) - lo).max())
        step = extent / ((1 << bits) - 1) if extent > 0 else 1.0
        return cls((float(lo[0]), float(lo[1]), float(lo[2])), step, bits)

    def within_float32(self) -> bool:
        """Whether every coordinate of the grid dequantises within the float32 range:
        max|origin| + 2^30 step <= FLOAT32_MAX, in binary64 (spec section 3.1)."""
        return max(abs(v) for v in self.origin) + COORD_LIMIT * self.step <= FLOAT32_MAX

    def quantize(self, positions: np.ndarray, frame: int = 0) -> np.ndarray:
        """Nearest grid coordinates (int64) of the float positions (V, 3) of frame ``frame``
        (the number only names the frame in the error)."""
        import numpy as np

        scaled = (positions.astype(np.float64) - np.asarray(self.origin)) / self.step
        if np.abs(scaled).max(initial=0.0) >= COORD_LIMIT:
            raise EncodingError(
                f"frame {frame} moves more than {COORD_LIMIT} quantisation steps from frame 0's box; "
                f"use fewer --bits")
        return np.floor(scaled + 0.5).astype(np.int64)

    def dequantize(self, q: np.ndarray) -> np.ndarray:
        """float32 positions of grid coordinates, by the formula the spec fixes."""
        import numpy as np

        return (np.asarray(self.origin) + q.astype(np.float64) * self.step).astype(np.float32)

    def dequantize_scatter(self, q_rank: np.ndarray, order: np.ndarray, out: np.ndarray) -> None:
        """``out[order] = dequantize(q_rank)`` in one pass (the decoder's last step per frame)."""
        import numpy as np

        _dequantize_scatter(q_rank, order, np.asarray(self.origin, dtype=np.float64), float(self.step), out)


@njit(cache=True)
def _dequantize_scatter(q_rank, order, origin, step, out):
    # Plain binary64 multiply and add, then one rounding to binary32 by the store into the
    # float32 ``out``: as ``dequantize`` (numba contracts nothing into fused multiply-adds
    # without fastmath).
    for j in range(q_rank.shape[0]):
        v = order[j]
        for axis in range(3):
            out[v, axis] = origin[axis] + float(q_rank[j, axis]) * step
