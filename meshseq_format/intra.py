"""Intra-frame (key frame) geometry prediction (spec "Intra frame").

Positions are integer grid coordinates in coding (rank) order.  The prediction of rank j:

- if j has n >= 1 parallelogram candidates (a, b, c) (see ``topology``): the mean of
  ``q[a] + q[b] - q[c]`` over them, ``floor((sum + n // 2) / n)`` per axis: one
  parallelogram is the paper's forward prediction, two are its bidirectional one;
- else, if it has K >= 1 earlier neighbours: ``floor((sum of q[u] + K // 2) / K)``;
- else, if j > 0: ``q[j - 1]``; for j = 0: (0, 0, 0).

The residual is ``q[j] - prediction``.  One kernel makes the prediction for both sides:
the decoder reconstructs rank by rank, and so does the encoder (``intra_encode``),
choosing each coordinate within an interval when a tolerance allows (lossless: the
interval is the coordinate, ``intra_residuals``).
"""

from __future__ import annotations

import numpy as np

from .errors import CorruptStreamError, EncodingError
from .kernels import njit
from .quantize import COORD_LIMIT, chosen_residual
from .topology import Topology


@njit(cache=True)
def _reconstruct(residuals, par_indptr, par_abc, nbr_indptr, nbr_indices, q, limit, lo, hi):
    """Fills q rank by rank; returns the first rank whose coordinate leaves the limit, or -1.
    With lo, hi empty the residuals are given (decoding); else the encoder's closed loop
    writes into residuals the ``chosen_residual`` landing each coordinate in lo..hi."""
    n = residuals.shape[0]
    choose = lo.shape[0] > 0
    for j in range(n):
        n_par = par_indptr[j + 1] - par_indptr[j]
        k = nbr_indptr[j + 1] - nbr_indptr[j]
        for axis in range(3):
            if n_par > 0:
                s = 0
                for p in range(par_indptr[j], par_indptr[j + 1]):
                    s += q[par_abc[p, 0], axis] + q[par_abc[p, 1], axis] - q[par_abc[p, 2], axis]
                pred = (s + n_par // 2) // n_par
            elif k > 0:
                s = 0
                for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
                    s += q[nbr_indices[p], axis]
                pred = (s + k // 2) // k
            elif j > 0:
                pred = q[j - 1, axis]
            else:
                pred = 0
            if choose:
                residuals[j, axis] = chosen_residual(pred, lo[j, axis], hi[j, axis])
            value = pred + residuals[j, axis]
            if value > limit or value < -limit:
                return j
            q[j, axis] = value
    return -1


def intra_reconstruct(residuals: np.ndarray, topo: Topology) -> np.ndarray:
    """Rank-ordered grid positions (V, 3) int64 from a key frame's residuals."""
    q = np.zeros_like(residuals, dtype=np.int64)
    none = np.zeros((0, 3), dtype=np.int64)
    bad = _reconstruct(residuals.astype(np.int64), topo.par_indptr, topo.par_abc, topo.nbr_indptr,
                       topo.nbr_indices, q, COORD_LIMIT, none, none)
    if bad >= 0:
        raise CorruptStreamError(f"key frame: vertex rank {bad} decodes outside the coordinate limit")
    return q


def intra_encode(lo: np.ndarray, hi: np.ndarray, topo: Topology) -> tuple[np.ndarray, np.ndarray]:
    """(residuals, q) of a key frame whose rank-ordered grid coordinates may be anything
    within lo..hi (V, 3) int64 (lo = hi: lossless): the decoder's reconstruction, choosing
    each residual as it goes (``chosen_residual``)."""
    residuals = np.empty_like(lo)
    q = np.zeros_like(lo)
    bad = _reconstruct(residuals, topo.par_indptr, topo.par_abc, topo.nbr_indptr, topo.nbr_indices, q,
                       COORD_LIMIT, lo, hi)
    if bad >= 0:
        raise EncodingError(f"key frame: vertex rank {bad} lies outside the coordinate limit")
    return residuals, q


def intra_residuals(q: np.ndarray, topo: Topology) -> np.ndarray:
    """The lossless residuals of one frame's rank-ordered grid positions ``q`` (V, 3) int64."""
    q = q.astype(np.int64, copy=False)
    return intra_encode(q, q, topo)[0]
