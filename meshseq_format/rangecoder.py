"""Adaptive binary range coder (spec section "Entropy coder").

Built like LZMA's range coder but not compatible with it: 12-bit probabilities (LZMA:
11) starting at 2048, the encoder's always-zero first byte not written (so the decoder's
init reads 4 bytes, not 5), and normalisation after each decision, not before.  Every
coded decision is a bit with an adaptive 12-bit probability of being 0; raw
("direct") bits have probability one half.

Decoder, normatively (all values unsigned 32-bit, ``byte()`` reads the next byte):

    init:        range = 0xFFFFFFFF; code = byte()<<24 | byte()<<16 | byte()<<8 | byte()
    decode_bit(p):
        bound = (range >> 12) * p
        if code < bound:  range = bound;  p += (4096 - p) >> 5;  bit = 0
        else:             code -= bound;  range -= bound;  p -= p >> 5;  bit = 1
        normalise
    decode_direct():
        range >>= 1
        if code >= range: code -= range; bit = 1  else bit = 0
        normalise
    normalise:   while range < 2^24: range <<= 8; code = (code << 8 | byte()) mod 2^32

Probabilities start at 2048.  Reading past the end of the coded bytes is an error.

Encoder and decoder state live in small numpy arrays so that the numba kernels of other
stages can code bits directly; ``BitEncoder``/``BitDecoder`` wrap them for Python callers.
(Numba's cache does not see changes to this file from the kernels that call it: after
editing it, delete ``meshseq_format/__pycache__``.)
"""

from __future__ import annotations

import numpy as np

from .errors import CorruptStreamError
from .kernels import njit

PROB_BITS = 12
PROB_ONE = 1 << PROB_BITS
PROB_INIT = PROB_ONE // 2
ADAPT_SHIFT = 5
TOP = 1 << 24
MASK32 = 0xFFFFFFFF

# Encoder state slots (uint64): low, range, cache, cache_size, output position.
E_LOW, E_RANGE, E_CACHE, E_CACHE_SIZE, E_POS = 0, 1, 2, 3, 4
# Decoder state slots (uint64): range, code, input position, error flag.
D_RANGE, D_CODE, D_POS, D_ERROR = 0, 1, 2, 3

#: Largest number of bytes one coded decision can add to the output.
MAX_BYTES_PER_DECISION = 4


def new_probs(n: int) -> np.ndarray:
    """A fresh table of ``n`` adaptive probabilities."""
    return np.full(n, PROB_INIT, dtype=np.uint16)


@njit(cache=True, inline="always")
def bit_length(x):
    """Bit length of x >= 0 (0 for 0), for the binarisations built on this coder."""
    n = 0
    while x > 0:
        n += 1
        x >>= 1
    return n


def new_encoder_state() -> np.ndarray:
    state = np.zeros(5, dtype=np.uint64)
    state[E_RANGE] = MASK32
    state[E_CACHE_SIZE] = 1
    return state


@njit(cache=True)
def _shift_low(state, out):
    low = state[E_LOW]
    if low < np.uint64(0xFF000000) or low >= np.uint64(1 << 32):
        carry = low >> np.uint64(32)
        temp = state[E_CACHE]
        while True:
            pos = state[E_POS]
            out[pos] = np.uint8((temp + carry) & np.uint64(0xFF))
            state[E_POS] = pos + np.uint64(1)
            temp = np.uint64(0xFF)
            state[E_CACHE_SIZE] -= np.uint64(1)
            if state[E_CACHE_SIZE] == 0:
                break
        state[E_CACHE] = (low >> np.uint64(24)) & np.uint64(0xFF)
    state[E_CACHE_SIZE] += np.uint64(1)
    state[E_LOW] = (low & np.uint64(0x00FFFFFF)) << np.uint64(8)


@njit(cache=True, inline="always")
def encode_at(state, out, p, bit):
    """Code ``bit`` with the probability ``p`` (of a 0, in units of 1/4096), not adapting it."""
    rng = state[E_RANGE]
    bound = (rng >> np.uint64(PROB_BITS)) * np.uint64(p)
    if bit == 0:
        state[E_RANGE] = bound
    else:
        state[E_LOW] += bound
        state[E_RANGE] = rng - bound
    while state[E_RANGE] < np.uint64(TOP):
        state[E_RANGE] = state[E_RANGE] << np.uint64(8)
        _shift_low(state, out)


@njit(cache=True, inline="always")
def adapted(p, bit):
    """Section 7's adaptation: the probability ``p`` after coding ``bit`` with it."""
    if bit == 0:
        return p + ((PROB_ONE - p) >> ADAPT_SHIFT)
    return p - (p >> ADAPT_SHIFT)


@njit(cache=True, inline="always")
def adapt(probs, index, bit):
    """Adapt the probability ``probs[index]`` after coding ``bit``."""
    probs[index] = adapted(probs[index], bit)


@njit(cache=True)
def encode_bit(state, out, probs, index, bit):
    """Code ``bit`` with the adaptive probability ``probs[index]``."""
    encode_at(state, out, probs[index], bit)
    adapt(probs, index, bit)


@njit(cache=True)
def encode_direct(state, out, value, nbits):
    """Code the ``nbits`` low bits of ``value``, most significant first, at probability 1/2."""
    for i in range(nbits - 1, -1, -1):
        state[E_RANGE] = state[E_RANGE] >> np.uint64(1)
        if (value >> i) & 1:
            state[E_LOW] += state[E_RANGE]
        while state[E_RANGE] < np.uint64(TOP):
            state[E_RANGE] = state[E_RANGE] << np.uint64(8)
            _shift_low(state, out)


@njit(cache=True)
def encoder_flush(state, out):
    for _ in range(5):
        _shift_low(state, out)


def new_decoder_state(data: np.ndarray) -> np.ndarray:
    """Decoder state positioned at the start of ``data`` (a uint8 array)."""
    if len(data) < 4:
        raise CorruptStreamError("range-coded data is shorter than its 4-byte preamble")
    state = np.zeros(4, dtype=np.uint64)
    state[D_RANGE] = MASK32
    state[D_CODE] = (int(data[0]) << 24) | (int(data[1]) << 16) | (int(data[2]) << 8) | int(data[3])
    state[D_POS] = 4
    return state


@njit(cache=True)
def _normalise(state, data):
    while state[D_RANGE] < np.uint64(TOP):
        state[D_RANGE] = state[D_RANGE] << np.uint64(8)
        pos = state[D_POS]
        byte = np.uint64(0)
        if pos < len(data):
            byte = np.uint64(data[pos])
        else:
            state[D_ERROR] = np.uint64(1)
        state[D_POS] = pos + np.uint64(1)
        state[D_CODE] = ((state[D_CODE] << np.uint64(8)) | byte) & np.uint64(MASK32)


@njit(cache=True, inline="always")
def decode_at(state, data, p):
    """Decode one bit coded with the probability ``p`` (of a 0, in units of 1/4096)."""
    rng = state[D_RANGE]
    bound = (rng >> np.uint64(PROB_BITS)) * np.uint64(p)
    if state[D_CODE] < bound:
        state[D_RANGE] = bound
        bit = 0
    else:
        state[D_CODE] -= bound
        state[D_RANGE] = rng - bound
        bit = 1
    _normalise(state, data)
    return bit


@njit(cache=True)
def decode_bit(state, data, probs, index):
    bit = decode_at(state, data, probs[index])
    adapt(probs, index, bit)
    return bit


@njit(cache=True)
def decode_direct(state, data, nbits):
    value = 0
    for _ in range(nbits):
        state[D_RANGE] = state[D_RANGE] >> np.uint64(1)
        bit = 0
        if state[D_CODE] >= state[D_RANGE]:
            state[D_CODE] -= state[D_RANGE]
            bit = 1
        value = (value << 1) | bit
        _normalise(state, data)
    return value


def _cost_table() -> np.ndarray:
    """Cost in bits of coding a 0 with probability p/4096, for the encoder's estimates."""
    p = np.arange(PROB_ONE, dtype=np.float64)
    p[0] = 0.5
    return -np.log2(p / PROB_ONE)


COST_OF_ZERO = _cost_table()


@njit(cache=True)
def bit_cost(probs, index, bit, cost_of_zero):
    """Estimated cost of ``bit`` and the same adaptation as ``encode_bit``, without output."""
    cost = probability_cost(probs[index], bit, cost_of_zero)
    adapt(probs, index, bit)
    return cost


@njit(cache=True, inline="always")
def probability_cost(p, bit, cost_of_zero):
    """Bits of coding ``bit`` with the probability ``p`` of a 0 (1/4096 units)."""
    return cost_of_zero[p] if bit == 0 else cost_of_zero[PROB_ONE - p]


# Section 16 (version 1.2): two-rate probabilities.  A variable (a, b, n) holds two
# 16-bit estimates of the probability of a 0, adapting at rates 2^-min(n + 1, 4) and
# 2^-min(n + 1, 7), and n, how often it was used (saturating at 6); the coder uses
# p = (a + b) >> 5, always in 4 .. 4091.  Packed into one int64 as a | b << 16 | n << 32.
TWO_RATE_ONE = 1 << 16
FAST_SHIFT, SLOW_SHIFT = 4, 7
TWO_RATE_COUNT_LIMIT = SLOW_SHIFT - 1
_HALF_MASK = TWO_RATE_ONE - 1


def pack_two_rate(a, b, n):
    """The packed two-rate variable (a, b, n)."""
    return a | b << 16 | n << 32


def unpack_two_rate(table: np.ndarray) -> np.ndarray:
    """(a, b, n) rows of packed two-rate variables."""
    table = np.asarray(table, dtype=np.int64)
    return np.stack([table & _HALF_MASK, (table >> 16) & _HALF_MASK, table >> 32], axis=-1)


TWO_RATE_INIT = pack_two_rate(1 << 15, 1 << 15, 0)


@njit(cache=True, inline="always")
def two_rate_p(v):
    """The 12-bit probability of a 0 that the packed two-rate variable v gives the coder."""
    return ((v & _HALF_MASK) + ((v >> 16) & _HALF_MASK)) >> 5


_SATURATED = TWO_RATE_COUNT_LIMIT << 32


@njit(cache=True, inline="always")
def two_rate_adapted(v, bit):
    """Section 16's adaptation: the packed variable v after coding ``bit`` with it."""
    a = v & _HALF_MASK
    b = (v >> 16) & _HALF_MASK
    if v >= _SATURATED:  # n = 6 (the common case): the final rates, constant shifts
        if bit == 0:
            a += (TWO_RATE_ONE - a) >> FAST_SHIFT
            b += (TWO_RATE_ONE - b) >> SLOW_SHIFT
        else:
            a -= a >> FAST_SHIFT
            b -= b >> SLOW_SHIFT
        return a | b << 16 | _SATURATED
    n = v >> 32
    fast = min(n + 1, FAST_SHIFT)
    slow = n + 1
    if bit == 0:
        a += (TWO_RATE_ONE - a) >> fast
        b += (TWO_RATE_ONE - b) >> slow
    else:
        a -= a >> fast
        b -= b >> slow
    return a | b << 16 | (n + 1) << 32


class BitEncoder:
    """Python-facing range encoder; ``finish()`` returns the coded bytes."""

    def __init__(self, capacity_decisions: int = 1024) -> None:
        self._state = new_encoder_state()
        self._out = np.zeros(capacity_decisions * MAX_BYTES_PER_DECISION + 16, dtype=np.uint8)

    def _reserve(self, decisions: int) -> None:
        need = int(self._state[E_POS]) + decisions * MAX_BYTES_PER_DECISION + 16
        if need > len(self._out):
            grown = np.zeros(max(need, 2 * len(self._out)), dtype=np.uint8)
            grown[: len(self._out)] = self._out
            self._out = grown

    def bit(self, probs: np.ndarray, index: int, bit: int) -> None:
        self._reserve(1)
        encode_bit(self._state, self._out, probs, index, bit)

    def direct(self, value: int, nbits: int) -> None:
        self._reserve(nbits)
        encode_direct(self._state, self._out, value, nbits)

    @property
    def state(self) -> np.ndarray:
        return self._state

    def buffer(self, decisions: int) -> np.ndarray:
        """The output buffer, grown to take ``decisions`` more decisions (for kernels)."""
        self._reserve(decisions)
        return self._out

    def finish(self) -> bytes:
        self._reserve(8)
        encoder_flush(self._state, self._out)
        end = int(self._state[E_POS])
        assert self._out[0] == 0, "the range encoder's first byte is always zero"
        return self._out[1:end].tobytes()


class BitDecoder:
    """Python-facing range decoder over ``data``; raises CorruptStreamError on overrun."""

    def __init__(self, data: bytes | np.ndarray) -> None:
        self._data = np.frombuffer(bytes(data), dtype=np.uint8) if not isinstance(data, np.ndarray) else data
        self._state = new_decoder_state(self._data)

    @property
    def state(self) -> np.ndarray:
        return self._state

    @property
    def data(self) -> np.ndarray:
        return self._data

    def check(self) -> None:
        """Raise if any decision so far needed bytes beyond the end of the data."""
        if self._state[D_ERROR]:
            raise CorruptStreamError("range-coded data ended before all its symbols were decoded")
