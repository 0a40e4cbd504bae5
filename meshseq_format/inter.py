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

The encoder chooses the weights (the paper's Lagrange solution for the alpha/beta/gamma
model, a least-squares fit per pattern, or uniform) and each frame's mode; the decoder
only applies what the stream says.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit

from .arrays import unique
from .errors import CorruptStreamError
from .quantize import COORD_LIMIT
from .topology import MAX_NEIGHBOURS, Topology

WEIGHT_BITS = 12
WEIGHT_ONE = 1 << WEIGHT_BITS
WEIGHT_LIMIT = (1 << 15) - 1
MASK_BITS = MAX_NEIGHBOURS * (MAX_NEIGHBOURS - 1) // 2

MODE_NONE, MODE_TEMPORAL, MODE_SPATIAL = 0, 1, 2
MODE_NAMES = ("none", "temporal", "spatial")


@dataclass(frozen=True, eq=False)
class WeightTable:
    """Fixed-point first-stage weights per pattern key, sorted by key.

    keys: (n,) int64, ``K << MASK_BITS | mask``; weights: list of (K,) int64 arrays.
    """

    keys: np.ndarray
    weights: tuple[np.ndarray, ...]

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


def _pair_structure(topo: Topology):
    """All ordered pairs (p, q) of flat neighbour slots within each rank's neighbourhood."""
    k = np.diff(topo.nbr_indptr)
    rows = np.repeat(np.arange(len(k)), k * k)
    base = np.repeat(topo.nbr_indptr[:-1], k * k)
    kk = np.repeat(k, k * k)
    local = np.arange(len(rows)) - np.repeat(np.cumsum(k * k) - k * k, k * k)
    p = base + local // np.maximum(kk, 1)
    q = base + local % np.maximum(kk, 1)
    return rows, p, q


def _uniform_fixed(k: int) -> np.ndarray:
    w = np.full(k, WEIGHT_ONE // k, dtype=np.int64)
    w[: WEIGHT_ONE % k] += 1
    return w


def _quantize_weights(w: np.ndarray) -> np.ndarray:
    """Round real weights summing to 1 to fixed point summing to exactly WEIGHT_ONE.

    Weights that would not fit the stream's range (an ill-conditioned fit) become uniform.
    """
    wi = np.round(w * WEIGHT_ONE).astype(np.int64)
    wi[int(np.argmax(np.abs(wi)))] += WEIGHT_ONE - int(wi.sum())
    if np.abs(wi).max() > WEIGHT_LIMIT:
        return _uniform_fixed(len(w))
    return wi


def _constrained_weights(gram: np.ndarray) -> np.ndarray | None:
    """argmin w^T G w subject to sum(w) = 1, i.e. G^-1 1 / (1^T G^-1 1); None if singular."""
    k = len(gram)
    regular = gram + np.eye(k) * (1e-6 * max(np.trace(gram) / k, 1e-12))
    try:
        x = np.linalg.solve(regular, np.ones(k))
    except np.linalg.LinAlgError:
        return None
    total = x.sum()
    if not np.isfinite(total) or abs(total) < 1e-300:
        return None
    return x / total


def lagrange_weights(k: int, mask: int, alpha: float, beta: float, gamma: float) -> np.ndarray:
    """The paper's eq. (12): w = A^-1 1 / sum(A^-1) with A from alpha, beta, gamma."""
    a = np.full((k, k), gamma, dtype=np.float64)
    bit = 0
    for m in range(k):
        for n in range(m + 1, k):
            if (mask >> bit) & 1:
                a[m, n] = a[n, m] = beta
            bit += 1
    np.fill_diagonal(a, alpha)
    w = _constrained_weights(a)
    return np.full(k, 1.0 / k) if w is None else w


class MotionStatistics:
    """Products of neighbours' motion differences, accumulated once over the frames.

    For rank j and neighbours u_m, u_n the sums over frames of
    ``(m_j - m_{u_m}) . (m_j - m_{u_n})`` give the paper's alpha (m = n), beta (u_m, u_n
    adjacent) and gamma (not adjacent), and per pattern the Gram matrix of a direct
    least-squares fit.  Every weight table of the encoder is derived from them.
    """

    #: At most this many motion frames, evenly spaced, enter the sums.
    MAX_FRAMES = 64

    def __init__(self, motion: np.ndarray, topo: Topology) -> None:
        self._topo = topo
        self._frames = motion
        if len(motion) > self.MAX_FRAMES:
            self._frames = motion[np.linspace(0, len(motion) - 1, self.MAX_FRAMES).round().astype(np.int64)]
        self._keys = pattern_keys(topo)
        k = np.diff(topo.nbr_indptr)
        self._present = unique(self._keys[k > 0]).values
        self._rows, self._p, self._q = _pair_structure(topo)
        self._local_p = self._p - topo.nbr_indptr[self._rows]
        self._local_q = self._q - topo.nbr_indptr[self._rows]

    @cached_property
    def _gram_flat(self) -> np.ndarray:
        topo = self._topo
        k = np.diff(topo.nbr_indptr)
        owner = np.repeat(np.arange(len(k)), k)
        gram = np.zeros(len(self._p), dtype=np.float64)
        for m in self._frames:
            diff = (m[owner] - m[topo.nbr_indices]).astype(np.float64)
            gram += np.einsum("ij,ij->i", diff[self._p], diff[self._q])
        return gram

    @cached_property
    def moments(self) -> dict[str, float]:
        """alpha, beta, gamma: mean products of the diagonal, adjacent and other pairs."""
        topo, rows = self._topo, self._rows
        diagonal = self._p == self._q
        lo, hi = np.minimum(self._local_p, self._local_q), np.maximum(self._local_p, self._local_q)
        kr = np.diff(topo.nbr_indptr)[rows]
        pair_bit = lo * kr - lo * (lo + 1) // 2 + (hi - lo - 1)
        off = ~diagonal
        adjacent = np.zeros(len(self._p), dtype=bool)
        adjacent[off] = (topo.pattern_mask[rows[off]] >> pair_bit[off]) & 1 == 1
        return {name: float(self._gram_flat[sel].mean()) if sel.any() else 0.0
                for name, sel in (("alpha", diagonal), ("beta", adjacent), ("gamma", off & ~adjacent))}

    def table(self, mode: str) -> WeightTable:
        """The weight table of ``mode``: "lagrange", "fitted" or "uniform"."""
        weights = []
        if mode == "fitted":
            # The pairs grouped by pattern, each group in its original order (a stable sort).
            pair_keys = self._keys[self._rows]
            by_key = np.argsort(pair_keys, kind="stable")
            bounds = np.searchsorted(pair_keys[by_key], self._present, side="left")
            ends = np.searchsorted(pair_keys[by_key], self._present, side="right")
        for i, key in enumerate(self._present):
            kk, mask = int(key >> MASK_BITS), int(key & ((1 << MASK_BITS) - 1))
            if mode == "uniform":
                weights.append(_uniform_fixed(kk))
                continue
            w = None
            if mode == "fitted":
                sel = by_key[bounds[i]:ends[i]]
                gram = np.zeros((kk, kk))
                np.add.at(gram, (self._local_p[sel], self._local_q[sel]), self._gram_flat[sel])
                w = _constrained_weights(gram)
            if w is None:
                w = lagrange_weights(kk, mask, **self.moments)
            weights.append(_quantize_weights(w))
        return WeightTable(self._present.astype(np.int64), tuple(weights))


@njit(cache=True)
def _first_stage(motion, nbr_indptr, nbr_indices, w_flat, mhat):
    half = np.int64(1 << (WEIGHT_BITS - 1))
    for j in range(motion.shape[0]):
        for axis in range(3):
            s = np.int64(0)
            for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
                s += w_flat[p] * motion[nbr_indices[p], axis]
            mhat[j, axis] = (s + half) >> WEIGHT_BITS


@njit(cache=True)
def _neighbour_mean(values, nbr_indptr, nbr_indices, out):
    for j in range(values.shape[0]):
        k = nbr_indptr[j + 1] - nbr_indptr[j]
        for axis in range(3):
            if k == 0:
                out[j, axis] = 0
                continue
            t = np.int64(0)
            for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
                t += values[nbr_indices[p], axis]
            out[j, axis] = (t + k // 2) // k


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


def threshold_mode(errors: np.ndarray, previous_errors: np.ndarray, t1: float, t2: float) -> int:
    """The paper's rule: correlation of this and last frame's error vectors picks the mode."""
    a = errors.astype(np.float64).ravel()
    b = previous_errors.astype(np.float64).ravel()
    denom = np.sqrt((a * a).sum() * (b * b).sum())
    corr = float((a * b).sum() / denom) if denom > 0 else 0.0
    if corr > t2:
        return MODE_TEMPORAL
    if corr < t1:
        return MODE_SPATIAL
    return MODE_NONE


@njit(cache=True)
def _reconstruct(residuals, mode, q_prev, e_prev, nbr_indptr, nbr_indices, w_flat, q, e, limit):
    """Decode one inter frame rank by rank; returns the first rank out of limits, or -1."""
    n = residuals.shape[0]
    half = np.int64(1 << (WEIGHT_BITS - 1))
    motion = np.empty((n, 3), dtype=np.int64)
    for j in range(n):
        start = nbr_indptr[j]
        end = nbr_indptr[j + 1]
        k = end - start
        for axis in range(3):
            s = np.int64(0)
            for p in range(start, end):
                s += w_flat[p] * motion[nbr_indices[p], axis]
            mhat = (s + half) >> WEIGHT_BITS
            if mode == 1:
                ehat = e_prev[j, axis]
            elif mode == 2 and k > 0:
                t = np.int64(0)
                for p in range(start, end):
                    t += e[nbr_indices[p], axis]
                ehat = (t + k // 2) // k
            else:
                ehat = np.int64(0)
            err = ehat + residuals[j, axis]
            value = q_prev[j, axis] + mhat + err
            if value > limit or value < -limit:
                return j
            e[j, axis] = err
            motion[j, axis] = mhat + err
            q[j, axis] = value
    return -1


def inter_reconstruct(residuals: np.ndarray, mode: int, base: np.ndarray, e_prev: np.ndarray,
                      topo: Topology, w_flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q, e) of an inter frame from its residuals, its base (the previous frame's q, or
    a spec 1.1 base) and the previous frame's e."""
    q = np.empty_like(base)
    e = np.empty_like(base)
    bad = _reconstruct(residuals, mode, base, e_prev, topo.nbr_indptr, topo.nbr_indices, w_flat, q, e,
                       COORD_LIMIT)
    if bad >= 0:
        raise CorruptStreamError(f"inter frame: vertex rank {bad} decodes outside the coordinate limit")
    return q, e
