"""Version 1.2 rotation-aware first stage (spec section 15), integer-exact.

A rigid part of a body turns; the paper's first stage (a weighted mean of the decoded
neighbours' motion) cannot follow a turn.  The rotation first stage predicts rank j at
frame t as its decoded neighbours' centroid in frame t plus its offset from their
centroid in frame t-1, turned by the rotation of j's *ring* (all its mesh neighbours,
at most ``topology.MAX_RING``) from frame t-2 to frame t-1: both frames are fully decoded, so
the rotation is estimated from the whole ring, and it assumes the part keeps turning
as it did.  The rotation is the pair of orthogonal integer frames (x along the ring's
farthest pair, z normal to it and the third point farthest off that line, y = z x x),
each vector scaled by a power of two to ``FRAME_BITS`` bits, and integer square roots
for their lengths: no floating point, the same bits everywhere.

Per inter frame the stream chooses the first stage (frame mode bits 4-5): LINEAR (1.0),
ROTATION (every rank whose ring gives a frame, the others LINEAR), or ADAPTIVE: per
rank, ROTATION when it would have predicted j's decoded neighbours in this frame with a
smaller sum of absolute errors than LINEAR (costs no bits: the decoder knows them).
"""

from __future__ import annotations

import numpy as np

from .kernels import njit
from .temporal import ADAPTIVE, LINEAR, ROTATION  # noqa: F401  (defined with the frame modes)
from .topology import Topology

#: Bits of the largest component of each normalised frame vector.
FRAME_BITS = 14


@njit(cache=True, inline="always")
def _bitlength(x):
    n = 0
    while x > 0:
        x >>= 1
        n += 1
    return n


@njit(cache=True, inline="always")
def isqrt(n):
    """The largest s with s * s <= n (0 <= n < 2^53)."""
    s = np.int64(np.sqrt(np.float64(n)))
    while s * s > n:
        s -= 1
    while (s + 1) * (s + 1) <= n:
        s += 1
    return s


@njit(cache=True, inline="always")
def _normalise(v):
    """Scale v by a power of two so that its largest |component| has FRAME_BITS bits
    (right shifts round towards minus infinity); False if v is zero."""
    big = max(abs(v[0]), max(abs(v[1]), abs(v[2])))
    if big == 0:
        return False
    shift = _bitlength(big) - FRAME_BITS
    for a in range(3):
        v[a] = v[a] >> shift if shift > 0 else v[a] << -shift
    return True


@njit(cache=True, inline="always")
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True, inline="always")
def rdiv(a, b):
    """a / b rounded to the nearest integer, halves up (b > 0)."""
    return (2 * a + b) // (2 * b)


@njit(cache=True, inline="always")
def _difference(p, u, v, out):
    for a in range(3):
        out[a] = p[u, a] - p[v, a]


@njit(cache=True, inline="always")
def _frame(p, um, un, uk, f, length, scratch):
    """Rows of f: x = N(p[un] - p[um]), z = N(x cross N(p[uk] - p[um])), y = N(z cross x),
    N normalising; ``length`` their integer lengths.  False when degenerate.  ``scratch``:
    a (4, 3) int64 work array (allocating per vertex made decoding 3x slower)."""
    x = scratch[0]
    b = scratch[1]
    z = scratch[2]
    y = scratch[3]
    _difference(p, un, um, x)
    _difference(p, uk, um, b)
    if not _normalise(x) or not _normalise(b):
        return False
    _cross(x, b, z)
    if not _normalise(z):
        return False
    _cross(z, x, y)
    if not _normalise(y):
        return False
    for a in range(3):
        f[0, a] = x[a]
        f[1, a] = y[a]
        f[2, a] = z[a]
    for i in range(3):
        length[i] = isqrt(f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2])
    return True


@njit(cache=True, inline="always")
def _ring_points(j, older, ring_indptr, ring_indices, scratch):
    """The ring points (m, n, k) that span j's frames, chosen in ``older``: the farthest
    pair (L1, first in m-major order), then the third point farthest (L1 of the cross
    product) off their line; (-1, -1, -1) when the ring has fewer than 3 points or is
    degenerate.  ``scratch``: a (4, 3) int64 work array."""
    start = ring_indptr[j]
    k = ring_indptr[j + 1] - start
    if k < 3:
        return -1, -1, -1
    best = np.int64(0)
    bm = -1
    bn = -1
    for m in range(k):
        um = ring_indices[start + m]
        for n in range(m + 1, k):
            un = ring_indices[start + n]
            d = abs(older[un, 0] - older[um, 0]) + abs(older[un, 1] - older[um, 1]) + abs(older[un, 2] - older[um, 2])
            if d > best:
                best, bm, bn = d, m, n
    if bm < 0:
        return -1, -1, -1
    um = ring_indices[start + bm]
    x = scratch[0]
    b = scratch[1]
    c = scratch[2]
    _difference(older, ring_indices[start + bn], um, x)
    _normalise(x)
    best = np.int64(0)
    bk = -1
    for i in range(k):
        if i == bm or i == bn:
            continue
        _difference(older, ring_indices[start + i], um, b)
        if not _normalise(b):
            continue
        _cross(x, b, c)
        d = abs(c[0]) + abs(c[1]) + abs(c[2])
        if d > best:
            best, bk = d, i
    if bk < 0:
        return -1, -1, -1
    return um, ring_indices[start + bn], ring_indices[start + bk]


@njit(cache=True, _nrt=False)
def _turned_offsets(q2, q1, ring_indptr, ring_indices, nbr_indptr, nbr_indices, turned, available, work):
    """Per rank j with K(j) > 0 and a ring frame: ``turned[j]`` = the rotation (q2 -> q1
    of j's ring) applied to D = K q1[j] - sum of q1 over N(j).  ``work``: a (13, 3) int64
    array; the kernel allocates nothing, so it runs without reference counting (1.7x
    faster)."""
    fa = work[0:3]
    fb = work[3:6]
    la = work[6]
    lb = work[7]
    d = work[8]
    scratch = work[9:13]
    for j in range(q1.shape[0]):
        available[j] = False
        start = nbr_indptr[j]
        k = nbr_indptr[j + 1] - start
        if k == 0:
            continue
        um, un, uk = _ring_points(j, q2, ring_indptr, ring_indices, scratch)
        if um < 0 or not _frame(q2, um, un, uk, fa, la, scratch) or not _frame(q1, um, un, uk, fb, lb, scratch):
            continue
        available[j] = True
        for a in range(3):
            s = np.int64(0)
            for p in range(start, start + k):
                s += q1[nbr_indices[p], a]
            d[a] = k * q1[j, a] - s
        for a in range(3):
            turned[j, a] = 0
        for i in range(3):
            s = rdiv(d[0] * fa[i, 0] + d[1] * fa[i, 1] + d[2] * fa[i, 2], la[i])
            for a in range(3):
                turned[j, a] += rdiv(s * fb[i, a], lb[i])


@njit(cache=True, inline="always")
def rotation_motion(j, axis, q_cur, q1, turned, nbr_indptr, nbr_indices):
    """The ROTATION first stage's mhat of rank j on one axis:
    ``(sum of q_cur over N(j) + turned[j] + K // 2) // K - q1[j]``."""
    k = nbr_indptr[j + 1] - nbr_indptr[j]
    s = turned[j, axis]
    for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
        s += q_cur[nbr_indices[p], axis]
    return (s + k // 2) // k - q1[j, axis]


@njit(cache=True, inline="always")
def uses_rotation(j, kind, available, linear_miss, rotation_miss, nbr_indptr, nbr_indices):
    """Whether rank j takes the ROTATION first stage under frame first-stage ``kind``."""
    if kind == LINEAR or not available[j]:
        return False
    if kind == ROTATION:
        return True
    lin = np.int64(0)
    rot = np.int64(0)
    for p in range(nbr_indptr[j], nbr_indptr[j + 1]):
        lin += linear_miss[nbr_indices[p]]
        rot += rotation_miss[nbr_indices[p]]
    return rot < lin


class RingRotations:
    """The turned offsets of one frame pair (q2 -> q1): what the ROTATION and ADAPTIVE
    first stages of the next frame need, computed before it is decoded."""

    def __init__(self, q2: np.ndarray, q1: np.ndarray, topo: Topology) -> None:
        self.turned = np.zeros_like(q1)
        self.available = np.zeros(len(q1), dtype=np.bool_)
        _turned_offsets(q2, q1, topo.ring_indptr, topo.ring_indices, topo.nbr_indptr, topo.nbr_indices,
                        self.turned, self.available, np.empty((13, 3), dtype=np.int64))
