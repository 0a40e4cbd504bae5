"""Uniform quantisation grid (spec "Quantisation").

The grid is fixed by frame 0: ``origin`` is its per-axis minimum and ``step`` spans its
largest extent with ``2**bits - 1`` steps.  Later frames may leave frame 0's box; their
grid coordinates only have to stay within ``COORD_LIMIT``.  Dequantisation, the one
floating-point operation of decoding, is ``float32(origin + q * step)`` in binary64.

For a tolerance instead of bits (``EncodeOptions.max_error`` E), the encoder's grid
has step ``2 E / ratio`` (the encoder tries a few ratios above 1) and each coordinate
may reconstruct to any grid value whose dequantised float32 lies within E of the
input: ``tolerance_bounds`` gives that interval, ``chosen_residual`` the residual the
encoder's closed loop picks in it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import EncodingError
from .kernels import njit
from .options import MAX_BITS, MIN_BITS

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

    @classmethod
    def for_tolerance(cls, frame0: np.ndarray, max_error: float, ratio: float) -> Grid:
        """The grid of a tolerance E: origin frame 0's minimum, step 2 E / ratio (so the
        interval of grid values within E of a coordinate spans about ``ratio`` steps);
        ``bits`` (informative in the stream) is the N_s whose grid is at least that fine,
        within 6..16.  A tolerance so large that this step would leave the float32 range
        of section 3.1 gets the coarsest step within it instead (any finer grid keeps E)."""
        import numpy as np

        lo = frame0.astype(np.float64).min(axis=0)
        extent = float((frame0.astype(np.float64).max(axis=0) - lo).max())
        largest = (FLOAT32_MAX - float(np.abs(lo).max())) / (2 * COORD_LIMIT)
        step = min(2.0 * max_error / ratio, largest) if largest > 0 else 2.0 * max_error / ratio
        bits = int(np.clip(np.ceil(np.log2(extent / step + 1.0)), MIN_BITS, MAX_BITS))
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
                f"use fewer --bits or a larger --max-error")
        return np.floor(scaled + 0.5).astype(np.int64)

    def tolerance_bounds(self, positions: np.ndarray, max_error: float,
                         frame: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) int64 like ``positions``: the grid coordinates whose dequantised float32
        lies within ``max_error`` of each input coordinate are exactly lo..hi (dequantisation
        is monotone, so checking both ends suffices).  EncodingError if an interval is empty
        (a tolerance below the float32 resolution of the coordinates)."""
        import numpy as np

        x = positions.astype(np.float64)
        origin = np.asarray(self.origin)
        self.quantize(positions, frame)  # the coordinate limit, with its message
        lo = np.ceil((x - max_error - origin) / self.step).astype(np.int64)
        hi = np.floor((x + max_error - origin) / self.step).astype(np.int64)
        # The float32 rounding of the decoded value may take an end just outside E.
        for _ in range(2):
            lo += np.abs(self.dequantize(lo) - x) > max_error
            hi -= np.abs(self.dequantize(hi) - x) > max_error
        if np.any(lo > hi) or np.any(np.abs(self.dequantize(lo) - x) > max_error) or \
                np.any(np.abs(self.dequantize(hi) - x) > max_error):
            raise EncodingError(f"frame {frame}: no float32 value of the grid lies within max_error "
                                f"{max_error!r} of a coordinate; use a larger --max-error")
        return lo, hi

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


@njit(cache=True, inline="always")
def chosen_residual(prediction, lo, hi):
    """The residual the encoder's closed loop codes for a coordinate that may reconstruct
    anywhere in lo..hi: 0 when the prediction is within (the dead zone), else the one of
    least magnitude, landing on the nearer end (lo = hi: the lossless residual)."""
    if prediction < lo:
        return lo - prediction
    if prediction > hi:
        return hi - prediction
    return 0
