"""Context-modelled entropy coding of one frame's integer residual vectors (spec sections 8 and 16).

Each residual component is binarised as a zero flag, a sign, the unary-coded bit length
``n`` of its magnitude and the ``n - 1`` magnitude bits below the leading one (the top
two adaptive, the rest direct).  Every adaptive decision's probability is chosen by a
context computed from what the decoder already knows: this frame's residuals of the
earlier neighbours (mean magnitude, signed sum), the vertex's residual of the previous
frame (``prev``), the previous frame's residuals of the earlier neighbours (signed sum)
and, for the magnitude, whether the sign just coded agrees with the neighbourhood's.

There are two codings.  ``SECTION_8`` (1.0) uses single-rate 12-bit probabilities.
``ADAPTIVE`` (1.2, section 16, signalled by a RESC chunk) uses two-rate probabilities
with a warm-up, and adds two classes of the vertex's own decaying residual history in
its segment: of its magnitude (``h``, in the zero flag's and the prefix's contexts) and
of its sign (``g``, in the sign's).  Section 8 is the special case with one class each.

Two independent tables, ``INTRA`` and ``INTER``, live in one ``ResidualModel``; each
is laid out as

    ZERO     + m * H + h                                                 m 0..49
    SIGN     + (((sv + 3) * 5 + pv + 2) * 3 + sp + 1) * G + g + G // 2  sv -3..3, pv -2..2, sp -1..1
    PREFIX   + ((m * H + h) * 3 + agree) * 16 + min(i - 1, 15)           agree 0..2, prefix step i >= 1
    MANTISSA + (pc * 16 + min(n - 2, 15)) * 3 + node - 1                 pc 0..2, node 1..3

with H = 1, G = 1 (h = g = 0) in section 8 and H = 6, G = 5 in section 16.

One kernel (``_code_frame``) defines the contexts and the binarisation once; it codes,
decodes or prices a frame by its ``op`` argument, a constant in each of the three
compiled entry points, so no Python runs per value.
"""

from __future__ import annotations

import numpy as np

from .errors import CorruptStreamError, EncodingError
from .kernels import njit
from .rangecoder import (COST_OF_ZERO, D_ERROR, PROB_INIT, TWO_RATE_INIT, BitDecoder, BitEncoder, adapted,
                         bit_length, decode_at, decode_direct, encode_at, encode_direct, probability_cost,
                         two_rate_adapted, two_rate_p)
from .syntax import ADAPTIVE, SECTION_8  # noqa: F401  (the codings are named with the RESC chunk)

INTRA, INTER = 0, 1

#: Largest residual magnitude the format can carry.
MAX_MAGNITUDE = 1 << 47
#: Largest bit length of a magnitude (that of 2^47).
MAX_BITS = 48
#: Most earlier neighbours a rank may have here (the format has at most 8); with
#: |r| <= 2^47 it keeps every context sum inside 64 bits.
MAX_K = 1 << 13

#: Section 16's history: after each INTER component v, H = H - (H >> 2) + 16 min(|v|, 64)
#: and G = G - (G >> 2) + 16 clamp(v, -64, 64); h = min(bitlength(H >> 4), 5) and
#: g = sign(G) min(bitlength(|G| >> 4), 2).
HISTORY_CLAMP = 64
H_CLASSES, G_CLASSES = 6, 5


def _layout(h_classes: int, g_classes: int) -> tuple[int, ...]:
    """(ZERO, SIGN, PREFIX, MANTISSA, size, H, G) of a table with these history classes
    (a tuple: the kernels see it as a constant)."""
    zero = 0
    sign = zero + 50 * h_classes
    prefix = sign + 105 * g_classes
    mantissa = prefix + 50 * h_classes * 3 * 16
    return zero, sign, prefix, mantissa, mantissa + 3 * 16 * 3, h_classes, g_classes


LAYOUT_8, LAYOUT_16 = _layout(1, 1), _layout(H_CLASSES, G_CLASSES)
L_ZERO, L_SIGN, L_PREFIX, L_MANTISSA, L_SIZE, L_H, L_G = range(7)
#: Probabilities per table: 2699 (section 8.1) and 15369 (section 16).
TABLE_SIZES = (LAYOUT_8[L_SIZE], LAYOUT_16[L_SIZE])
#: Bytes of a ResidualModel's two tables per coding (uint16 probabilities; packed int64 variables).
TABLE_BYTES = (2 * TABLE_SIZES[0] * 2, 2 * TABLE_SIZES[1] * 8)

_ENCODE, _DECODE, _COST = 0, 1, 2
_OK, _BAD_NEIGHBOURS, _BAD_VALUE = 0.0, -1.0, -2.0
_INVALID = 1 << 62


class ResidualModel:
    """All adaptive state of one segment's residual coding: ``probs[kind]`` (a column of
    uint16 probabilities for section 8, of packed two-rate variables for section 16,
    ``rangecoder.unpack_two_rate``) and, for section 16, the per-rank history
    ``history[0]`` = H, ``history[1]`` = G (created on first use)."""

    __slots__ = ("coding", "probs", "history")

    def __init__(self, coding: int = SECTION_8) -> None:
        if coding not in (SECTION_8, ADAPTIVE):
            raise ValueError(f"unknown residual coding {coding!r}")
        self.coding = coding
        if coding == SECTION_8:
            self.probs = np.full((2, TABLE_SIZES[0], 1), PROB_INIT, dtype=np.uint16)
        else:
            self.probs = np.full((2, TABLE_SIZES[1], 1), TWO_RATE_INIT, dtype=np.int64)
        self.history = np.zeros((2, 0, 3), dtype=np.int64)

    def copy(self) -> ResidualModel:
        """An independent model in the same state (e.g. to try a frame's coding modes)."""
        other = ResidualModel.__new__(ResidualModel)
        other.coding = self.coding
        other.probs = self.probs.copy()
        other.history = self.history.copy()
        return other

    def _history_for(self, n: int) -> np.ndarray:
        """The history of a frame of n ranks (all zero at first; empty for section 8)."""
        if self.coding == ADAPTIVE and self.history.shape[1] != n:
            self.history = np.zeros((2, n, 3), dtype=np.int64)
        return self.history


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
def _contexts(k, s, t, u, p, h_sum, g_sum, layout):
    """(zero entry, sign entry, prefix base, pc) of one component (spec 8.2 and 16).

    k = K(j); s, t = sums of |r[u]| and of r[u] over N(j) in this frame; u = sum of
    prev[u] over N(j); p = prev[j]; h_sum, g_sum = the rank's history H and G.  All of one axis.
    """
    pa = abs(p)
    pb = np.int64(pa >= 1) + np.int64(pa >= 2) + np.int64(pa >= 4) + np.int64(pa >= 8)
    nb = 9
    sv = 0
    if k > 0:
        nb = _log_ratio(4 * s, k, 8)
        sv = _sign(t) * _log_ratio(2 * abs(t), k, 3)
    pv = _sign(p) * min(pa, 2)
    g_classes = layout[L_G]
    h = _log_ratio(h_sum, 16, layout[L_H] - 1)              # min(bitlength(H >> 4), 5)
    g = _sign(g_sum) * _log_ratio(abs(g_sum), 16, g_classes // 2)
    mh = (nb * 5 + pb) * layout[L_H] + h
    lean = _sign(_sign(t) + _sign(p))
    sign_entry = layout[L_SIGN] + (((sv + 3) * 5 + pv + 2) * 3 + _sign(u) + 1) * g_classes + g + g_classes // 2
    return layout[L_ZERO] + mh, sign_entry, layout[L_PREFIX] + mh * 3 * 16, lean, min(pb, 2)


@njit(cache=True, inline="always")
def _code_bit(op, state, buf, probs, coding, index, bit, cost_of_zero, bits):
    """Encode, decode or price one adaptive decision; returns (the bit, bits so far)."""
    v = probs[index, 0]
    p = v if coding == 0 else two_rate_p(v)
    if op == _ENCODE:
        encode_at(state, buf, p, bit)
    elif op == _DECODE:
        bit = decode_at(state, buf, p)
    else:
        bits += probability_cost(p, bit, cost_of_zero)
    probs[index, 0] = adapted(v, bit) if coding == 0 else two_rate_adapted(v, bit)
    return bit, bits


@njit(cache=True, inline="always")
def _code_value(op, state, buf, probs, coding, layout, x, c, cost_of_zero, bits):
    """Code (or decode, or price) one component with contexts c (section 8.3's
    binarisation); returns (the value or _INVALID, bits so far)."""
    zero_entry, sign_entry, prefix_base, lean, pc = c
    nonzero, bits = _code_bit(op, state, buf, probs, coding, zero_entry, np.int64(x != 0), cost_of_zero, bits)
    if nonzero == 0:
        return 0, bits
    negative, bits = _code_bit(op, state, buf, probs, coding, sign_entry, np.int64(x < 0), cost_of_zero, bits)
    mag = abs(x)
    length = bit_length(mag)  # known when coding or pricing; found by the prefix when decoding
    base = prefix_base + ((1 - 2 * negative) * lean + 1) * 16
    n = 1
    while True:
        more, bits = _code_bit(op, state, buf, probs, coding, base + min(n - 1, 15), np.int64(n < length),
                               cost_of_zero, bits)
        if more == 0:
            break
        n += 1
        if n > MAX_BITS:
            return _INVALID, bits
    base = layout[L_MANTISSA] + (pc * 16 + min(n - 2, 15)) * 3
    top = 1
    for i in range(min(n - 1, 2)):
        bit, bits = _code_bit(op, state, buf, probs, coding, base + top - 1, (mag >> (n - 2 - i)) & 1,
                              cost_of_zero, bits)
        top = 2 * top + bit
    if n > 3:
        if op == _ENCODE:
            encode_direct(state, buf, mag, n - 3)
        elif op == _DECODE:
            mag = (top << (n - 3)) | decode_direct(state, buf, n - 3)
            if mag > MAX_MAGNITUDE:
                return _INVALID, bits
        else:
            bits += n - 3
    else:
        mag = top
    return mag - 2 * negative * mag, bits


@njit(cache=True, inline="always")
def _update_history(history, j, a, x):
    """Section 16's history update of rank j, axis a, after its INTER component x."""
    clamped = min(max(x, -HISTORY_CLAMP), HISTORY_CLAMP)
    history[0, j, a] += 16 * abs(clamped) - (history[0, j, a] >> 2)
    history[1, j, a] += 16 * clamped - (history[1, j, a] >> 2)


@njit(cache=True, inline="always")
def _code_frame(op, state, buf, probs, coding, layout, kind, res, indptr, indices, prev, history, acc,
                cost_of_zero):
    """Code, decode (into res) or price one frame.  Returns the bits (pricing), _OK, or an
    error status (_BAD_NEIGHBOURS, _BAD_VALUE)."""
    bits = 0.0
    with_history = coding == 1
    for j in range(res.shape[0]):
        if op == _DECODE and state[D_ERROR]:
            return _OK  # the data ran out: the caller raises (BitDecoder.check)
        k = _neighbour_sums(j, res, prev, indptr, indices, acc)
        if k < 0:
            return _BAD_NEIGHBOURS
        for a in range(3):
            h_sum = history[0, j, a] if with_history else 0
            g_sum = history[1, j, a] if with_history else 0
            c = _contexts(k, acc[a], acc[3 + a], acc[6 + a], prev[j, a], h_sum, g_sum, layout)
            x, bits = _code_value(op, state, buf, probs, coding, layout, res[j, a], c, cost_of_zero, bits)
            if x == _INVALID:
                return _BAD_VALUE
            if op == _DECODE:
                res[j, a] = x
            if with_history and kind == INTER:
                _update_history(history, j, a, x)
    return bits if op == _COST else _OK


# The frame kernels allocate nothing, so they run without numba's reference counting
# (_nrt=False): otherwise array increfs/decrefs that numba fails to prune around the
# inlined coder calls halve the speed.


# One compiled entry point per operation and coding: the coding is a constant in each,
# so the compiler drops the other coding's branches from the inlined per-bit code.

@njit(cache=True, _nrt=False)
def _encode_plain(state, out, probs, kind, res, indptr, indices, prev, history, acc):
    return _code_frame(_ENCODE, state, out, probs, SECTION_8, LAYOUT_8, kind, res, indptr, indices, prev, history,
                       acc, COST_OF_ZERO)


@njit(cache=True, _nrt=False)
def _encode_adaptive(state, out, probs, kind, res, indptr, indices, prev, history, acc):
    return _code_frame(_ENCODE, state, out, probs, ADAPTIVE, LAYOUT_16, kind, res, indptr, indices, prev, history,
                       acc, COST_OF_ZERO)


@njit(cache=True, _nrt=False)
def _decode_plain(state, data, probs, kind, res, indptr, indices, prev, history, acc):
    return _code_frame(_DECODE, state, data, probs, SECTION_8, LAYOUT_8, kind, res, indptr, indices, prev, history,
                       acc, COST_OF_ZERO)


@njit(cache=True, _nrt=False)
def _decode_adaptive(state, data, probs, kind, res, indptr, indices, prev, history, acc):
    return _code_frame(_DECODE, state, data, probs, ADAPTIVE, LAYOUT_16, kind, res, indptr, indices, prev, history,
                       acc, COST_OF_ZERO)


#: What the pricing kernels pass where the coder's state and bytes would be (never used).
_NO_STATE = np.zeros(5, dtype=np.uint64)
_NO_BYTES = np.zeros(1, dtype=np.uint8)


@njit(cache=True, _nrt=False)
def _cost_plain(probs, kind, res, indptr, indices, prev, history, acc, cost_of_zero):
    return _code_frame(_COST, _NO_STATE, _NO_BYTES, probs, SECTION_8, LAYOUT_8, kind, res, indptr, indices, prev,
                       history, acc, cost_of_zero)


@njit(cache=True, _nrt=False)
def _cost_adaptive(probs, kind, res, indptr, indices, prev, history, acc, cost_of_zero):
    return _code_frame(_COST, _NO_STATE, _NO_BYTES, probs, ADAPTIVE, LAYOUT_16, kind, res, indptr, indices, prev,
                       history, acc, cost_of_zero)


_ENCODE_FRAME = (_encode_plain, _encode_adaptive)
_DECODE_FRAME = (_decode_plain, _decode_adaptive)
_FRAME_COST = (_cost_plain, _cost_adaptive)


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
    """Code one frame's (V, 3) residuals (rows in coding order), adapting ``model``."""
    res, indptr, indices, prev = _encoder_inputs(kind, residuals, nbr_indptr, nbr_indices, prev)
    # A component takes its zero flag and, if it is not zero, 2 n more decisions: sign,
    # n prefix steps, n - 1 mantissa bits (n = bit length, exact in binary64: |r| <= 2^47).
    bit_lengths = np.frexp(res.astype(np.float64))[1]
    decisions = res.size + 2 * int(bit_lengths.sum())
    out = enc.buffer(decisions)
    status = _ENCODE_FRAME[model.coding](enc.state, out, model.probs[kind], kind, res,
                           indptr, indices, prev, model._history_for(len(res)), _scratch())
    if status == _BAD_NEIGHBOURS:
        raise EncodingError("each neighbour list must name only ranks below its own")


def decode_residuals(dec: BitDecoder, model: ResidualModel, kind: int,
                     nbr_indptr: np.ndarray, nbr_indices: np.ndarray, prev: np.ndarray) -> np.ndarray:
    """Decode one frame's (V, 3) int64 residuals, adapting ``model``."""
    indptr, indices, prev = _frame_inputs(kind, nbr_indptr, nbr_indices, prev, CorruptStreamError)
    res = np.zeros(prev.shape, dtype=np.int64)
    status = _DECODE_FRAME[model.coding](dec.state, dec.data, model.probs[kind], kind, res,
                           indptr, indices, prev, model._history_for(len(res)), _scratch())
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
    bits = _FRAME_COST[model.coding](model.probs[kind].copy(), kind, res, indptr,
                       indices, prev, model._history_for(len(res)).copy(), _scratch(), COST_OF_ZERO)
    if bits == _BAD_NEIGHBOURS:
        raise EncodingError("each neighbour list must name only ranks below its own")
    return float(bits)
