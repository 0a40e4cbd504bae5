"""The encoder's choice of first-stage weights (informative): the paper's Lagrange
solution for its alpha/beta/gamma motion model, a least-squares fit per neighbourhood
pattern, or uniform weights, and for ``weights="auto"`` whichever of the three codes a
sample of the frames in the fewest bits.  The table it returns is what the PRED chunk
carries; how the decoder applies it is ``inter``'s normative rule.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from .arrays import unique
from .inter import MASK_BITS, WEIGHT_LIMIT, WEIGHT_ONE, WeightTable, first_stage, pattern_keys
from .residuals import INTER, ResidualModel, residuals_cost
from .topology import Topology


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


def uniform_fixed(k: int) -> np.ndarray:
    """The plain mean's fixed-point weights for K neighbours, summing to exactly WEIGHT_ONE."""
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
        return uniform_fixed(len(w))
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
                weights.append(uniform_fixed(kk))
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


#: Inter frames sampled to choose the weights when ``weights="auto"``.
AUTO_SAMPLE_FRAMES = 8


def _motion(q_rank: np.ndarray, count: int) -> np.ndarray:
    """Frame-to-frame motion at ``count`` evenly spaced frames (all of them when there
    are no more), computed without holding the motion of the whole sequence."""
    n_motion = len(q_rank) - 1
    if n_motion <= count:
        return np.diff(q_rank, axis=0)
    picks = np.unique(np.linspace(0, n_motion - 1, count).round().astype(np.int64))
    return q_rank[picks + 1] - q_rank[picks]


def choose_weights(q_rank: np.ndarray, topo: Topology, mode: str) -> WeightTable:
    """The weight table of ``mode``; for "auto", the candidate whose sampled frames cost least."""
    statistics = MotionStatistics(_motion(q_rank, MotionStatistics.MAX_FRAMES), topo)
    if mode != "auto":
        return statistics.table(mode)
    if len(q_rank) == 1:
        return statistics.table("uniform")
    sample = _motion(q_rank, AUTO_SAMPLE_FRAMES)
    zeros = np.zeros_like(q_rank[0])
    best, best_bits = None, np.inf
    for candidate in ("lagrange", "fitted", "uniform"):
        table = statistics.table(candidate)
        w_flat = table.per_neighbour(topo)
        bits = sum(residuals_cost(ResidualModel(), INTER, m - first_stage(m, topo, w_flat), topo.nbr_indptr,
                                  topo.nbr_indices, zeros) for m in sample)
        if bits < best_bits:
            best, best_bits = table, bits
    return best
