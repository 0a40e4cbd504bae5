"""Intra-frame (key frame) geometry prediction (spec "Intra frame").

Positions are integer grid coordinates in coding (rank) order.  The prediction of rank j:

- if j has n >= 1 parallelogram candidates (a, b, c) (see ``topology``): the mean of
  ``q[a] + q[b] - q[c]`` over them, ``floor((sum + n // 2) / n)`` per axis: one
  parallelogram is the paper's forward prediction, two are its bidirectional one;
- else, if it has K >= 1 earlier neighbours: ``floor((sum of q[u] + K // 2) / K)``;
- else, if j > 0: ``q[j - 1]``; for j = 0: (0, 0, 0).

The residual is ``q[j] - prediction``.  One kernel computes the prediction for both
sides: the encoder, which knows every q, applies it to each rank; the decoder
reconstructs rank by rank.
"""

from __future__ import annotations

import numpy as np

from .errors import CorruptStreamError
from .kernels import njit
from .quantize import COORD_LIMIT
from .topology import Topology


@njit(cache=True)
def _intra_pass(q, residuals, decode, par_indptr, par_abc, nbr_indptr, nbr_indices, limit):
    """The prediction of every rank, in rank order, from the ranks before it: the one
    implementation for both sides.  Encoding (``decode`` False) fills ``residuals`` from
    a known ``q``; decoding fills ``q`` from ``residuals`` and returns the first rank
    whose coordinate leaves ``limit`` (or -1)."""
    for j in range(q.shape[0]):
        n_par = par_indptr[j + 1] - par_indptr[j]
        k = nbr_indptr[j + 1] - nbr_indptr[j]
        for axis in range(3):
            if n_par > 0:
                s = 0
                for p in range(par_indptr[j], par_indptr[j + 1]):
                    s += q[par_abc[p, 0], axis] + q[par_abc[p, 1], axis] - q[par_abc[p, 2], axis]
                prediction = (s + n_par // 2) // n_par
            elif k > 0:
                s = 0
                for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
                    s += q[nbr_indices[p], axis]
                prediction = (s + k // 2) // k
            elif j > 0:
                prediction = q[j - 1, axis]
            else:
                prediction = 0
            if decode:
                value = prediction + residuals[j, axis]
                if value > limit or value < -limit:
                    return j
                q[j, axis] = value
            else:
                residuals[j, axis] = q[j, axis] - prediction
    return -1


def intra_residuals(q: np.ndarray, topo: Topology) -> np.ndarray:
    """Residuals of one frame's rank-ordered grid positions ``q`` (V, 3) int64 (encoder side)."""
    residuals = np.empty_like(q, dtype=np.int64)
    _intra_pass(q.astype(np.int64, copy=False), residuals, False, topo.par_indptr, topo.par_abc, topo.nbr_indptr,
                topo.nbr_indices, COORD_LIMIT)
    return residuals


def intra_reconstruct(residuals: np.ndarray, topo: Topology) -> np.ndarray:
    """Rank-ordered grid positions (V, 3) int64 from a key frame's residuals."""
    q = np.zeros_like(residuals, dtype=np.int64)
    bad = _intra_pass(q, residuals.astype(np.int64, copy=False), True, topo.par_indptr, topo.par_abc,
                      topo.nbr_indptr, topo.nbr_indices, COORD_LIMIT)
    if bad >= 0:
        raise CorruptStreamError(f"key frame: vertex rank {bad} decodes outside the coordinate limit")
    return q
