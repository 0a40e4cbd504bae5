"""Context-modelled entropy coding of one frame's integer residual vectors (spec "Residual coding").

Each residual component is binarised as a zero flag, a sign, the unary-coded bit length
``n`` of its magnitude and the ``n - 1`` magnitude bits below the leading one (the top
two adaptive, the rest direct).  Every adaptive decision's probability is chosen by a
context computed from what the decoder already knows: this frame's residuals of the
earlier neighbours (mean magnitude, signed sum), the vertex's residual of the previous
frame (``prev``), the previous frame's residuals of the earlier neighbours (signed sum)
and, for the magnitude, whether the sign just coded agrees with the neighbourhood's.

Two independent table sets, ``INTRA`` and ``INTER``, live in one ``ResidualModel``; each
is a flat array of ``TABLE_SIZE`` probabilities laid out as

    ZERO_BASE     + m                                             m 0..49
    SIGN_BASE     + ((sv + 3) * 5 + pv + 2) * 3 + sp + 1          sv -3..3, pv -2..2, sp -1..1
    PREFIX_BASE   + (m * 3 + agree) * 16 + min(i - 1, 15)         agree 0..2, prefix step i >= 1
    MANTISSA_BASE + (pc * 16 + min(n - 2, 15)) * 3 + node - 1     pc 0..2, node 1..3

with the context values of the spec's section "Residual coding" (8.2).

Each frame is coded by one numba kernel (encode, decode, cost) so no Python runs per value.
"""

from __future__ import annotations

import numpy as np

from .errors import CorruptStreamError, EncodingError
from .kernels import njit
from .rangecoder import (COST_OF_ZERO, D_ERROR, PROB_INIT, BitDecoder, BitEncoder, bit_cost, bit_length,
                         decode_bit, decode_direct, encode_bit, encode_direct)

INTRA, INTER = 0, 1

#: Largest residual magnitude the format can carry.
MAX_MAGNITUDE = 1 << 47
#: Largest bit length of a magnitude (that of 2^47).
MAX_BITS = 48
#: Most earlier neighbours a rank may have here (the format has at most 8); with
#: |r| <= 2^47 it keeps every context sum inside 64 bits.
MAX_K = 1 << 13

ZERO_BASE = 0
SIGN_BASE = ZERO_BASE + 50
PREFIX_BASE = SIGN_BASE + 105
MANTISSA_BASE = PREFIX_BASE + 150 * 16
TABLE_SIZE = MANTISSA_BASE + 3 * 16 * 3

_OK, _BAD_NEIGHBOURS, _BAD_VALUE = 0, 1, 2
_INVALID = 1 << 62


class ResidualModel:
    """All adaptive probabilities of one segment's residual coding: ``probs[kind]``."""

    __slots__ = ("probs",)

    def __init__(self) -> None:
        self.probs = np.full((2, TABLE_SIZE), PROB_INIT, dtype=np.uint16)

    def copy(self) -> ResidualModel:
        """An independent model in the same state (e.g. to try a frame's coding modes)."""
        other = ResidualModel.__new__(ResidualModel)
        other.probs = self.probs.copy()
        return other


@njit(cache=True, inline="always")
def _sign(x):
    """-1, 0 or 1."""
    return np.int64(x > 0) - np.int64(x < 0)


@njit(cache=True, inline="always")
def _log_ratio(t, k, cap):
    """min(bit length of t // k, cap) for t >= 0, k > 0; branch-free, without a division."""
    n = 0
    for b in range(cap):
        n += np.int64(t >= (k << b))
    return n


@njit(cache=True, inline="always")
def _contexts(k, s, t, u, p):
    """(m, sign entry, lean, pc) of one component (spec 8.2).

    k = K(j); s, t = sums of |r[u]| and of r[u] over N(j) in this frame; u = sum of
    prev[u] over N(j); p = prev[j].  All of one axis.
    """
    pa = abs(p)
    pb = np.int64(pa >= 1) + np.int64(pa >= 2) + np.int64(pa >= 4) + np.int64(pa >= 8)
    nb = 9
    sv = 0
    if k > 0:
        nb = _log_ratio(4 * s, k, 8)
        sv = _sign(t) * _log_ratio(2 * abs(t), k, 3)
    pv = _sign(p) * min(pa, 2)
    return (nb * 5 + pb, SIGN_BASE + ((sv + 3) * 5 + pv + 2) * 3 + _sign(u) + 1,
            _sign(_sign(t) + _sign(p)), min(pb, 2))


@njit(cache=True, inline="always")
def _neighbour_sums(j, res, prev, indptr, indices, acc):
    """acc[a], acc[3 + a], acc[6 + a] = sums of |r[u]|, r[u], prev[u] over N(j) per axis a;
    return K(j), or -1 if N(j) names a rank that is not below j."""
    s0 = s1 = s2 = t0 = t1 = t2 = u0 = u1 = u2 = 0
    lo = indptr[j]
    hi = indptr[j + 1]
    k = hi - lo
    for e in range(lo, hi):
        u = indices[e]
        if u < 0 or u >= j:
            k = -1
            u = 0
        r = res[u, 0]
        s0 += abs(r)
        t0 += r
        r = res[u, 1]
        s1 += abs(r)
        t1 += r
        r = res[u, 2]
        s2 += abs(r)
        t2 += r
        u0 += prev[u, 0]
        u1 += prev[u, 1]
        u2 += prev[u, 2]
    acc[0] = s0
    acc[1] = s1
    acc[2] = s2
    acc[3] = t0
    acc[4] = t1
    acc[5] = t2
    acc[6] = u0
    acc[7] = u1
    acc[8] = u2
    return k


@njit(cache=True, inline="always")
def _encode_value(state, out, probs, x, c):
    """Code component x with contexts c = (m, sign entry, lean, pc)."""
    m, sidx, lean, pc = c
    encode_bit(state, out, probs, ZERO_BASE + m, np.int64(x != 0))
    if x == 0:
        return
    negative = np.int64(x < 0)
    encode_bit(state, out, probs, sidx, negative)
    mag = abs(x)
    n = bit_length(mag)
    base = PREFIX_BASE + (m * 3 + (1 - 2 * negative) * lean + 1) * 16
    for i in range(1, n + 1):
        encode_bit(state, out, probs, base + min(i - 1, 15), np.int64(i < n))
    base = MANTISSA_BASE + (pc * 16 + min(n - 2, 15)) * 3
    node = 1
    for i in range(min(n - 1, 2)):
        bit = (mag >> (n - 2 - i)) & 1
        encode_bit(state, out, probs, base + node - 1, bit)
        node = 2 * node + bit
    encode_direct(state, out, mag, max(n - 3, 0))


@njit(cache=True, inline="always")
def _decode_value(state, data, probs, c):
    """The decoded component, or _INVALID for an impossible prefix or magnitude."""
    m, sidx, lean, pc = c
    if decode_bit(state, data, probs, ZERO_BASE + m) == 0:
        return 0
    negative = decode_bit(state, data, probs, sidx)
    base = PREFIX_BASE + (m * 3 + (1 - 2 * negative) * lean + 1) * 16
    n = 1
    while decode_bit(state, data, probs, base + min(n - 1, 15)) == 1:
        n += 1
        if n > MAX_BITS:
            return _INVALID
    base = MANTISSA_BASE + (pc * 16 + min(n - 2, 15)) * 3
    mag = 1
    for _ in range(min(n - 1, 2)):
        mag = 2 * mag + decode_bit(state, data, probs, base + mag - 1)
    if n > 3:
        mag = (mag << (n - 3)) | decode_direct(state, data, n - 3)
        if mag > MAX_MAGNITUDE:
            return _INVALID
    return mag - 2 * negative * mag


@njit(cache=True, inline="always")
def _value_cost(probs, x, c, cost_of_zero):
    """Estimated bits of coding x as _encode_value does, adapting probs the same way."""
    m, sidx, lean, pc = c
    bits = bit_cost(probs, ZERO_BASE + m, np.int64(x != 0), cost_of_zero)
    if x == 0:
        return bits
    negative = np.int64(x < 0)
    bits += bit_cost(probs, sidx, negative, cost_of_zero)
    mag = abs(x)
    n = bit_length(mag)
    base = PREFIX_BASE + (m * 3 + (1 - 2 * negative) * lean + 1) * 16
    for i in range(1, n + 1):
        bits += bit_cost(probs, base + min(i - 1, 15), np.int64(i < n), cost_of_zero)
    base = MANTISSA_BASE + (pc * 16 + min(n - 2, 15)) * 3
    node = 1
    for i in range(min(n - 1, 2)):
        bit = (mag >> (n - 2 - i)) & 1
        bits += bit_cost(probs, base + node - 1, bit, cost_of_zero)
        node = 2 * node + bit
    return bits + max(n - 3, 0)


# The frame kernels allocate nothing, so they run without numba's reference counting
# (_nrt=False): otherwise array increfs/decrefs that numba fails to prune around the
# inlined coder calls halve the speed.


@njit(cache=True, _nrt=False)
def _encode_frame(state, out, probs, res, indptr, indices, prev, acc):
    """Code res into out; False if a neighbour list names a rank that is not earlier."""
    for j in range(res.shape[0]):
        k = _neighbour_sums(j, res, prev, indptr, indices, acc)
        if k < 0:
            return False
        for a in range(3):
            c = _contexts(k, acc[a], acc[3 + a], acc[6 + a], prev[j, a])
            _encode_value(state, out, probs, res[j, a], c)
    return True


@njit(cache=True, _nrt=False)
def _decode_frame(state, data, probs, res, indptr, indices, prev, acc):
    """Decode into res; _OK (also when the data ran out: see D_ERROR) or an error status."""
    for j in range(res.shape[0]):
        if state[D_ERROR]:
            return _OK
        k = _neighbour_sums(j, res, prev, indptr, indices, acc)
        if k < 0:
            return _BAD_NEIGHBOURS
        for a in range(3):
            c = _contexts(k, acc[a], acc[3 + a], acc[6 + a], prev[j, a])
            x = _decode_value(state, data, probs, c)
            if x == _INVALID:
                return _BAD_VALUE
            res[j, a] = x
    return _OK


@njit(cache=True, _nrt=False)
def _frame_cost(probs, res, indptr, indices, prev, acc, cost_of_zero):
    """Estimated bits of coding res (adapting probs); -1 for an invalid neighbour list."""
    bits = 0.0
    for j in range(res.shape[0]):
        k = _neighbour_sums(j, res, prev, indptr, indices, acc)
        if k < 0:
            return -1.0
        for a in range(3):
            c = _contexts(k, acc[a], acc[3 + a], acc[6 + a], prev[j, a])
            bits += _value_cost(probs, res[j, a], c, cost_of_zero)
    return bits


def _scratch() -> np.ndarray:
    """Room for the kernels' nine per-rank neighbour sums (they allocate nothing)."""
    return np.empty(9, dtype=np.int64)


def _int_array(x: np.ndarray, shape: tuple[int, ...], what: str, error: type,
               limit: int | None = None) -> np.ndarray:
    """``x`` as a C-contiguous int64 array of ``shape`` (values within +-limit), or raise."""
    a = np.asarray(x)
    if a.dtype.kind not in "iu" or a.shape != shape:
        raise error(f"{what} must be an integer array of shape {shape}, got {a.dtype} {a.shape}")
    if limit is not None and a.size and (a.max() > limit or a.min() < -limit):
        raise error(f"{what} exceed the residual magnitude limit 2^47")
    return np.ascontiguousarray(a, dtype=np.int64)


def _frame_inputs(kind: int, nbr_indptr: np.ndarray, nbr_indices: np.ndarray, prev: np.ndarray,
                  error: type) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked int64 (indptr, indices, prev); ``error`` names what a bad argument raises."""
    if kind not in (INTRA, INTER):
        raise error(f"residual kind must be INTRA (0) or INTER (1), got {kind!r}")
    indptr = np.asarray(nbr_indptr)
    if indptr.ndim != 1 or len(indptr) < 1:
        raise error("nbr_indptr must be a one-dimensional array of V + 1 offsets")
    n = len(indptr) - 1
    indptr = _int_array(indptr, (n + 1,), "nbr_indptr", error)
    indices = np.asarray(nbr_indices)
    indices = _int_array(indices, (indices.size,), "nbr_indices", error)
    counts = np.diff(indptr)
    if indptr[0] != 0 or indptr[-1] != len(indices) or (n and (counts.min() < 0 or counts.max() > MAX_K)):
        raise error(f"nbr_indptr must rise from 0 to len(nbr_indices) by steps of 0..{MAX_K}")
    prev = _int_array(prev, (n, 3), "prev", error, MAX_MAGNITUDE)
    return indptr, indices, prev


def _encoder_inputs(kind: int, residuals: np.ndarray, nbr_indptr: np.ndarray, nbr_indices: np.ndarray,
                    prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Checked int64 (residuals, indptr, indices, prev) for the encoder side."""
    indptr, indices, prev = _frame_inputs(kind, nbr_indptr, nbr_indices, prev, EncodingError)
    res = _int_array(residuals, prev.shape, "residuals", EncodingError, MAX_MAGNITUDE)
    return res, indptr, indices, prev


def encode_residuals(enc: BitEncoder, model: ResidualModel, kind: int, residuals: np.ndarray,
                     nbr_indptr: np.ndarray, nbr_indices: np.ndarray, prev: np.ndarray) -> None:
    """Code one frame's (V, 3) residuals (rows in coding order), adapting ``model[kind]``."""
    res, indptr, indices, prev = _encoder_inputs(kind, residuals, nbr_indptr, nbr_indices, prev)
    # A component takes its zero flag and, if it is not zero, 2 n more decisions: sign,
    # n prefix steps, n - 1 mantissa bits (n = bit length, exact in binary64: |r| <= 2^47).
    bit_lengths = np.frexp(res.astype(np.float64))[1]
    decisions = res.size + 2 * int(bit_lengths.sum())
    out = enc.buffer(decisions)
    if not _encode_frame(enc.state, out, model.probs[kind], res, indptr, indices, prev, _scratch()):
        raise EncodingError("each neighbour list must name only ranks below its own")


def decode_residuals(dec: BitDecoder, model: ResidualModel, kind: int,
                     nbr_indptr: np.ndarray, nbr_indices: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """Decode one frame's (V, 3) int64 residuals, adapting ``model[kind]``."""
    indptr, indices, prev = _frame_inputs(kind, nbr_indptr, nbr_indices, prev, CorruptStreamError)
    res = np.zeros(prev.shape, dtype=np.int64)
    status = _decode_frame(dec.state, dec.data, model.probs[kind], res, indptr, indices, prev, _scratch())
    dec.check()
    if status == _BAD_NEIGHBOURS:
        raise CorruptStreamError("a neighbour list names a rank that is not below its own")
    if status == _BAD_VALUE:
        raise CorruptStreamError("a residual's magnitude exceeds the limit 2^47")
    return res


def residuals_cost(model: ResidualModel, kind: int, residuals: np.ndarray,
                   nbr_indptr: np.ndarray, nbr_indices: np.ndarray, prev: np.ndarray) -> float:
    """Estimated coded size in bits of one frame's residuals; ``model`` is left untouched."""
    res, indptr, indices, prev = _encoder_inputs(kind, residuals, nbr_indptr, nbr_indices, prev)
    bits = _frame_cost(model.probs[kind].copy(), res, indptr, indices, prev, _scratch(), COST_OF_ZERO)
    if bits < 0:
        raise EncodingError("each neighbour list must name only ranks below its own")
    return float(bits)
