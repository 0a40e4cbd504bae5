"""The encoder's choice of a low-rank base (informative; spec section 17): which mean
shape, basis shapes and weights a SHAP chunk holds, if any.

The grid trajectory matrix (T x 3V, rank order) minus its rounded mean is decomposed
by SVD.  Only a matrix that K <= 16 components, fewer than a third of the frames,
describe to within the grid's rounding noise (the RMS of what they leave below
``TAIL_RMS`` steps) gets a candidate: morph targets (K targets: rank K) and rigidly
moving parts.  Shape k is component k at full
strength (its largest weight scaled to 1), its weights in [-1, 1]; the candidates over
K (from the smallest that passes, a few more) and the fractional bits F and G are
priced: the SHAP payload's bytes plus the range-coded bytes of what the low-rank
bases leave, on a sample of frames.  Whether the stream keeps the cheapest
candidate is decided by the encoder on the coded stream (``encoder.encode``).
"""

from __future__ import annotations

import math

import numpy as np

from .rangecoder import BitEncoder
from .residuals import INTER, ResidualModel, encode_residuals
from .shapes import Shapes, write_shapes
from .syntax import MAX_SHAPES, ShapeHeader
from .topology import Topology

#: RMS (grid steps) that K components may leave for K to be tried: rounding to the
#: grid alone leaves 1/sqrt(12) = 0.29.  The full SVD runs only if the vertices of a
#: sample (every GATE_STRIDE-th) pass a looser bar.
TAIL_RMS = 0.4
GATE_STRIDE = 8
GATE_RMS = 0.4
#: A basis of K shapes is tried only for more than FRAMES_PER_SHAPE x K frames (K + 1
#: fields cost about as much as K + 1 key frames).
FRAMES_PER_SHAPE = 3
#: Basis sizes tried beyond the smallest that passes.
EXTRA_SHAPES = 2
SHAPE_BITS = (0, 2, 4, 6)
WEIGHT_BITS = (12, 14, 16)
#: Frames whose residuals price a candidate, unless the sequence has at most
#: ``WHOLE_VERTEX_FRAMES``: then all of them.
SAMPLED_FRAMES = 16
WHOLE_VERTEX_FRAMES = 1 << 16


def _quantised(mean: np.ndarray, u: np.ndarray, s: np.ndarray, vt: np.ndarray, k: int, shape_bits: int,
               weight_bits: int, n_vertices: int) -> Shapes:
    coefficients = u[:, :k] * s[:k]
    peak = np.abs(coefficients).max(axis=0)
    weights = np.floor(coefficients / peak * (1 << weight_bits) + 0.5).astype(np.int64)
    fields = np.floor(vt[:k] * peak[:, None] * (1 << shape_bits) + 0.5).astype(np.int64)
    header = ShapeHeader(shape_bits, weight_bits, tuple(map(tuple, weights.tolist())))
    return Shapes(header, mean.reshape(n_vertices, 3), fields.reshape(k, n_vertices, 3))


def _tail_rms(s: np.ndarray, size: int) -> np.ndarray:
    """For each k, the RMS over ``size`` values of what the first k of the singular
    values ``s`` leave."""
    return np.sqrt(np.concatenate([np.cumsum((s ** 2)[::-1])[::-1], [0.0]]) / size)


def choose_shapes(q_rank: np.ndarray, topo: Topology) -> Shapes | None:
    """The cheapest low-rank base candidate for the (T, V, 3) grid frames, or None when
    no few shapes describe them (judged first on every ``GATE_STRIDE``-th vertex)."""
    n_frames, n_vertices = q_rank.shape[:2]
    most = min(MAX_SHAPES, (n_frames - 1) // FRAMES_PER_SHAPE)   # shapes much fewer than frames
    if most < 1:
        return None
    sample = q_rank[:, ::GATE_STRIDE].reshape(n_frames, -1).astype(np.float64)
    sample -= np.floor(sample.mean(axis=0) + 0.5)
    # The sample's singular values from its T x T Gram matrix: cheap for long rows.
    sampled_s = np.sqrt(np.clip(np.linalg.eigvalsh(sample @ sample.T)[::-1], 0.0, None))
    if not np.any(_tail_rms(sampled_s, sample.size)[1:most + 1] <= GATE_RMS):
        return None
    x = q_rank.reshape(n_frames, -1).astype(np.float64)
    mean = np.floor(x.mean(axis=0) + 0.5)
    u, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    tail = _tail_rms(s, x.size)
    rank = int(np.count_nonzero(s > s[0] * 1e-12)) if s.size and s[0] > 0 else 0
    passing = [k for k in range(1, min(most, rank) + 1) if tail[k] <= TAIL_RMS]
    if not passing:
        return None
    every = 1 if n_frames * n_vertices <= WHOLE_VERTEX_FRAMES else math.ceil(n_frames / SAMPLED_FRAMES)
    sampled = range(0, n_frames, every)
    priced: dict[tuple[int, int, int], tuple[float, Shapes]] = {}

    def price(k: int, shape_bits: int, weight_bits: int) -> float:
        if (k, shape_bits, weight_bits) not in priced:
            shapes = _quantised(mean.astype(np.int64), u, s, vt, k, shape_bits, weight_bits, n_vertices)
            cost = len(write_shapes(shapes, topo)) + _residual_bytes(q_rank, shapes, sampled, topo) * every
            priced[k, shape_bits, weight_bits] = cost, shapes
        return priced[k, shape_bits, weight_bits][0]

    for k in range(passing[0], min(passing[0] + EXTRA_SHAPES, most, rank) + 1):
        for shape_bits in SHAPE_BITS:
            for weight_bits in WEIGHT_BITS:
                price(k, shape_bits, weight_bits)
    return min(priced.values(), key=lambda priced_shapes: priced_shapes[0])[1]


def _residual_bytes(q_rank: np.ndarray, shapes: Shapes, frames: range, topo: Topology) -> int:
    """Range-coded bytes of what the low-rank bases leave of ``frames``, coded in a row
    (no first stage: an estimate)."""
    enc = BitEncoder(capacity_decisions=8 * 3 * q_rank.shape[1])
    model = ResidualModel()
    prev = np.zeros_like(q_rank[0])
    for t in frames:
        r = q_rank[t] - shapes.base(t)
        encode_residuals(enc, model, INTER, r, topo.nbr_indptr, topo.nbr_indices, prev)
        prev = r
    return len(enc.finish())
