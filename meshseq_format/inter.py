"""Inter-frame prediction: the paper's two stages (spec "Inter frames").

For rank j with neighbourhood N(j) = (u_1..u_K) (``topology``) and motion vectors
m = q(t) - q(t-1) on the integer grid:

1. First stage: ``mhat_j = (sum_k w_k * m[u_k] + 2**(P-1)) >> P`` (arithmetic shift,
   P = ``WEIGHT_BITS``), with the weights of j's pattern key from the stream's weight
   table; K = 0 gives mhat = 0.  The error vector is ``e_j = m_j - mhat_j``.
2. Error-vector prediction, one mode per frame:
   NONE: ehat = 0;  TEMPORAL: ehat = e_j of the previous frame (0 in a segment's first
   inter frame);  SPATIAL: ``floor((sum of e[u_k] + K // 2) / K)`` over N(j) in this
   frame (0 when K = 0).
   The coded residual is ``r_j = e_j - ehat_j``.

This module holds the normative rules only, shared by both sides; the encoder's choices
live apart: the weights (the paper's Lagrange solution for the alpha/beta/gamma model, a
least-squares fit per pattern, or uniform) in ``weight_search``, each frame's mode in
``encoder``.  The decoder only applies what the stream says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import CorruptStreamError, EncodingError
from .kernels import njit
from .patterns import MASK_BITS, WEIGHT_BITS, WEIGHT_LIMIT, WEIGHT_ONE  # noqa: F401  (the weights' facts)
from .quantize import COORD_LIMIT, chosen_residual
from .rotation import ADAPTIVE, LINEAR, RingRotations, rotation_motion, uses_rotation
from .temporal import MODE_NAMES, MODE_NONE, MODE_SPATIAL, MODE_TEMPORAL  # noqa: F401  (defined with the modes)
from .topology import Topology


@dataclass(frozen=True, eq=False)
class WeightTable:
    """Fixed-point first-stage weights per pattern key, sorted by key.

    keys: (n,) int64, ``K << MASK_BITS | mask``; weights: list of (K,) int64 arrays.
    """

    keys: np.ndarray
    weights: tuple[np.ndarray, ...]

    @classmethod
    def from_lists(cls, keys: list[int], weights: list[list[int]]) -> WeightTable:
        """The table of PRED's lists (``syntax.read_pred``)."""
        return cls(np.array(keys, dtype=np.int64), tuple(np.array(w, dtype=np.int64) for w in weights))

    def per_neighbour(self, topo: Topology) -> np.ndarray:
        """Weights aligned with ``topo.nbr_indices``; CorruptStreamError if a key is missing."""
        keys = pattern_keys(topo)
        used = np.diff(topo.nbr_indptr) > 0
        slot = np.searchsorted(self.keys, keys)
        slot_ok = slot < len(self.keys)
        found = np.zeros(len(keys), dtype=bool)
        found[slot_ok] = self.keys[slot[slot_ok]] == keys[slot_ok]
        if np.any(used & ~found):
            rank = int(np.nonzero(used & ~found)[0][0])
            raise CorruptStreamError(f"weight table has no entry for the pattern of vertex rank {rank}")
        flat = np.concatenate(self.weights) if self.weights else np.zeros(0, dtype=np.int64)
        offsets = np.zeros(len(self.weights) + 1, dtype=np.int64)
        offsets[1:] = np.cumsum([len(w) for w in self.weights])
        k = np.diff(topo.nbr_indptr)
        starts = offsets[np.where(used, slot, 0)]
        within = np.arange(len(topo.nbr_indices)) - np.repeat(topo.nbr_indptr[:-1], k)
        return flat[np.repeat(starts, k) + within] if len(flat) else np.zeros(0, dtype=np.int64)


def pattern_keys(topo: Topology) -> np.ndarray:
    return (topo.pattern_k << MASK_BITS) | topo.pattern_mask


@njit(cache=True, inline="always")
def _weighted_prediction(values, j, axis, nbr_indptr, nbr_indices, w_flat):
    """The first stage for rank j: ``(sum_k w_k * values[u_k] + 2**(P-1)) >> P``."""
    s = np.int64(0)
    for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
        s += w_flat[p] * values[nbr_indices[p], axis]
    return (s + np.int64(1 << (WEIGHT_BITS - 1))) >> WEIGHT_BITS


@njit(cache=True, inline="always")
def _rounded_mean(values, j, axis, nbr_indptr, nbr_indices):
    """The SPATIAL prediction for rank j: ``floor((sum of values[u_k] + K // 2) / K)``, 0 if K = 0."""
    k = nbr_indptr[j + 1] - nbr_indptr[j]
    if k == 0:
        return np.int64(0)
    t = np.int64(0)
    for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
        t += values[nbr_indices[p], axis]
    return (t + k // 2) // k


@njit(cache=True)
def _first_stage(motion, nbr_indptr, nbr_indices, w_flat, mhat):
    for j in range(motion.shape[0]):
        for axis in range(3):
            mhat[j, axis] = _weighted_prediction(motion, j, axis, nbr_indptr, nbr_indices, w_flat)


@njit(cache=True)
def _neighbour_mean(values, nbr_indptr, nbr_indices, out):
    for j in range(values.shape[0]):
        for axis in range(3):
            out[j, axis] = _rounded_mean(values, j, axis, nbr_indptr, nbr_indices)


def first_stage(motion: np.ndarray, topo: Topology, w_flat: np.ndarray) -> np.ndarray:
    """mhat (V, 3) for one frame's rank-ordered motion vectors (encoder side)."""
    mhat = np.empty_like(motion)
    _first_stage(motion, topo.nbr_indptr, topo.nbr_indices, w_flat, mhat)
    return mhat


def spatial_error_prediction(errors: np.ndarray, topo: Topology) -> np.ndarray:
    """ehat of the SPATIAL mode: rounded mean of the neighbours' error vectors."""
    out = np.empty_like(errors)
    _neighbour_mean(errors, topo.nbr_indptr, topo.nbr_indices, out)
    return out


def mode_residuals(errors: np.ndarray, previous_errors: np.ndarray, topo: Topology) -> list[np.ndarray]:
    """The residual r = e - ehat of one frame under each mode, indexed by mode number."""
    return [errors, errors - previous_errors, errors - spatial_error_prediction(errors, topo)]


@njit(cache=True, _nrt=False)
def _reconstruct(residuals, mode, q_prev, e_prev, nbr_indptr, nbr_indices, w_flat, kind, turned, available,
                 q, e, limit, lo, hi, motion, misses, stages):
    """Decode one inter frame rank by rank; returns the first rank out of limits, or -1.
    ``kind`` is the frame's first stage (spec 15; LINEAR for 1.0 and 1.1 frames), with
    ``turned`` and ``available`` its ring rotations (unused for LINEAR).  With lo, hi
    empty the residuals are given (decoding); else the encoder's closed loop writes into
    residuals the ``chosen_residual`` landing each coordinate in lo..hi.  ``motion`` (V, 3),
    ``misses`` (2, V, zeros) and ``stages`` (2, 3) are work arrays (``_work``): the
    kernel allocates nothing, so it runs without reference counting, which made it 2x
    slower."""
    n = residuals.shape[0]
    choose = lo.shape[0] > 0
    linear_miss = misses[0]
    rotation_miss = misses[1]
    linear = stages[0]
    rotated = stages[1]
    for j in range(n):
        for axis in range(3):
            linear[axis] = _weighted_prediction(motion, j, axis, nbr_indptr, nbr_indices, w_flat)
        rotate = uses_rotation(j, kind, available, linear_miss, rotation_miss, nbr_indptr, nbr_indices)
        if kind != LINEAR and available[j]:
            for axis in range(3):
                rotated[axis] = rotation_motion(j, axis, q, q_prev, turned, nbr_indptr, nbr_indices)
        for axis in range(3):
            mhat = rotated[axis] if rotate else linear[axis]
            if mode == MODE_TEMPORAL:
                ehat = e_prev[j, axis]
            elif mode == MODE_SPATIAL:
                ehat = _rounded_mean(e, j, axis, nbr_indptr, nbr_indices)
            else:
                ehat = np.int64(0)
            if choose:
                residuals[j, axis] = chosen_residual(q_prev[j, axis] + mhat + ehat, lo[j, axis], hi[j, axis])
            err = ehat + residuals[j, axis]
            value = q_prev[j, axis] + mhat + err
            if value > limit or value < -limit:
                return j
            e[j, axis] = err
            motion[j, axis] = mhat + err
            q[j, axis] = value
        if kind == ADAPTIVE:
            lin = np.int64(0)
            rot = np.int64(0)
            for axis in range(3):
                lin += abs(motion[j, axis] - linear[axis])
                rot += abs(motion[j, axis] - rotated[axis])
            linear_miss[j] = lin
            rotation_miss[j] = rot if available[j] else lin
    return -1


def _work(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_reconstruct``'s work arrays for a frame of n ranks: motion, misses, stages."""
    return np.empty((n, 3), dtype=np.int64), np.zeros((2, n), dtype=np.int64), np.empty((2, 3), dtype=np.int64)


def _rotation_inputs(rotations: RingRotations | None, kind: int) -> tuple[np.ndarray, np.ndarray]:
    """(turned, available) for ``_reconstruct``: empty for the LINEAR first stage."""
    if kind == LINEAR:
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.bool_)
    return rotations.turned, rotations.available


def inter_reconstruct(residuals: np.ndarray, mode: int, base: np.ndarray, e_prev: np.ndarray,
                      topo: Topology, w_flat: np.ndarray,
                      rotations: RingRotations | None = None, kind: int = LINEAR) -> tuple[np.ndarray, np.ndarray]:
    """(q, e) of an inter frame from its residuals, its base (the previous frame's q, or
    a spec 1.1 base) and the previous frame's e; a 1.2 rotation first stage ``kind``
    takes the ring ``rotations`` of the two frames before it."""
    q = np.empty_like(base)
    e = np.empty_like(base)
    none = np.zeros((0, 3), dtype=np.int64)
    bad = _reconstruct(residuals, mode, base, e_prev, topo.nbr_indptr, topo.nbr_indices, w_flat, kind,
                       *_rotation_inputs(rotations, kind), q, e, COORD_LIMIT, none, none, *_work(len(base)))
    if bad >= 0:
        raise CorruptStreamError(f"inter frame: vertex rank {bad} decodes outside the coordinate limit")
    return q, e


def inter_encode(lo: np.ndarray, hi: np.ndarray, mode: int, base: np.ndarray, e_prev: np.ndarray,
                 topo: Topology, w_flat: np.ndarray, rotations: RingRotations | None = None,
                 kind: int = LINEAR) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(residuals, q, e) of an inter frame whose rank-ordered grid coordinates may be
    anything within lo..hi (V, 3) int64 (lo = hi: lossless): the decoder's reconstruction
    from the decoded base and e_prev (and, for a 1.2 first stage ``kind``, the ring
    ``rotations``), choosing each residual as it goes."""
    residuals = np.empty_like(lo)
    q = np.empty_like(lo)
    e = np.empty_like(lo)
    bad = _reconstruct(residuals, mode, base, e_prev, topo.nbr_indptr, topo.nbr_indices, w_flat, kind,
                       *_rotation_inputs(rotations, kind), q, e, COORD_LIMIT, lo, hi, *_work(len(lo)))
    if bad >= 0:
        raise EncodingError(f"inter frame: vertex rank {bad} lies outside the coordinate limit")
    return residuals, q, e
