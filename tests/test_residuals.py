"""Residual coding: round trips, a decoder written from the spec text, costs, limits, hostile data.

The truth here is independent of the numba kernels: decode(encode(x)) == x, a plain
Python decoder that follows spec sections 8 (residual coding) and 7 (entropy coder) line by line,
hand-worked table entries and probabilities, and the order-0 entropy as a baseline.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from meshseq_conformance.reference import geometry as reference
from meshseq_conformance.reference.rangecoder import RangeDecoder

from meshseq_format.errors import CorruptStreamError, EncodingError
from meshseq_format.rangecoder import BitDecoder, BitEncoder, new_probs, unpack_two_rate
from meshseq_format.residuals import (ADAPTIVE, INTER, INTRA, MAX_MAGNITUDE, SECTION_8, ResidualModel,
                                      decode_residuals, encode_residuals, residuals_cost)

LIMIT = 2 ** 47

# Table layout as the spec writes it (8.1): offsets of ZERO, SIGN, PREFIX, MANTISSA and the size.
ZERO, SIGN, PREFIX, MANTISSA, TABLE = 0, 50, 155, 2555, 2699


# ------------------------------------------------------------------ fixtures

def random_neighbours(n: int, rng: np.random.Generator, max_k: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """CSR of up to max_k distinct earlier ranks per rank, ascending."""
    rows = []
    for j in range(n):
        k = int(rng.integers(0, min(j, max_k) + 1))
        rows.append(np.sort(rng.choice(j, size=k, replace=False)) if k else np.zeros(0, np.int64))
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    indices = np.concatenate(rows).astype(np.int64) if indptr[-1] else np.zeros(0, np.int64)
    return indptr, indices


def grid_neighbours(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Earlier neighbours on an n x n grid triangulated along one diagonal, row-major ranks."""
    rows = []
    for y in range(n):
        for x in range(n):
            nb = []
            if y > 0:
                nb.append((y - 1) * n + x)
                if x + 1 < n:
                    nb.append((y - 1) * n + x + 1)
            if x > 0:
                nb.append(y * n + x - 1)
            rows.append(sorted(nb))
    indptr = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    return indptr, np.array([u for r in rows for u in r], dtype=np.int64)


def mean_prediction(values: np.ndarray, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """floor(mean of the earlier neighbours' values + 1/2) per rank (0 without neighbours)."""
    k = np.diff(indptr)
    sums = np.zeros_like(values)
    np.add.at(sums, np.repeat(np.arange(len(k)), k), values[indices])
    kk = np.maximum(k, 1)[:, None]
    return np.where(k[:, None] > 0, (2 * sums + kk) // (2 * kk), 0)


def smooth_motion_residuals(n: int = 24, frames: int = 16) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Stage-1 residuals of a waving grid quantised to 12 bits (like samba's, but synthetic)."""
    indptr, indices = grid_neighbours(n)
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    u, v = u.ravel(), v.ravel()
    t = np.arange(frames)[:, None]
    pos = np.stack([u + 0.01 * np.sin(3 * v + 0.2 * t),
                    v + 0.01 * np.cos(2 * u + 0.15 * t),
                    0.05 * np.sin(6 * u + 0.3 * t) * np.cos(4 * v - 0.1 * t)], axis=-1)
    step = 1.0 / (2 ** 12 - 1)
    q = np.floor(pos / step + 0.5).astype(np.int64)
    motion = np.diff(q, axis=0)
    residuals = [m - mean_prediction(m, indptr, indices) for m in motion]
    return residuals, indptr, indices


CODINGS = pytest.mark.parametrize("coding", [SECTION_8, ADAPTIVE], ids=["section-8", "section-16"])


def encode_frames(frames, kinds, indptr, indices, coding=SECTION_8) -> bytes:
    enc = BitEncoder()
    model = ResidualModel(coding)
    prev = {INTRA: np.zeros_like(frames[0]), INTER: np.zeros_like(frames[0])}
    for r, kind in zip(frames, kinds):
        encode_residuals(enc, model, kind, r, indptr, indices, prev[kind])
        prev[kind] = r
    return enc.finish()


def decode_frames(data, kinds, indptr, indices, n, coding=SECTION_8) -> list[np.ndarray]:
    dec = BitDecoder(data)
    model = ResidualModel(coding)
    prev = {INTRA: np.zeros((n, 3), np.int64), INTER: np.zeros((n, 3), np.int64)}
    out = []
    for kind in kinds:
        r = decode_residuals(dec, model, kind, indptr, indices, prev[kind])
        prev[kind] = r
        out.append(r)
    return out


def mixed_magnitudes(shape, rng) -> np.ndarray:
    """Zeros, +-1, +-2, powers of two and their neighbours up to 2^47, and random values."""
    special = [0, 1, -1, 2, -2, 3, LIMIT, -LIMIT, LIMIT - 1, 1 - LIMIT]
    special += [s * (2 ** e + d) for e in range(2, 47) for d in (-1, 0, 1) for s in (1, -1)]
    special = np.array(special, dtype=np.int64)
    picks = special[rng.integers(0, len(special), size=shape)]
    small = rng.integers(-5, 6, size=shape)
    return np.where(rng.random(shape) < 0.5, small, picks)


# ------------------------------------------------------------- the spec-literal reference decoder

def reference_residuals(rc, tables, kind, indptr, indices, prev) -> np.ndarray:
    """One frame through conformance.reference (written from the spec, no library code)."""
    topo = SimpleNamespace(N=[[int(u) for u in indices[indptr[j]:indptr[j + 1]]] for j in range(len(indptr) - 1)])
    ref_kind = reference.INTRA if kind == INTRA else reference.INTER
    return np.array(reference.residuals(rc, tables, ref_kind, prev.tolist(), topo), dtype=np.int64)


def test_a_decoder_written_from_the_spec_reads_the_stream_and_ends_with_the_same_tables():
    rng = np.random.default_rng(7)
    n = 40
    indptr, indices = random_neighbours(n, rng)
    kinds = [INTRA, INTER, INTER, INTRA, INTER]
    frames = [mixed_magnitudes((n, 3), rng) for _ in kinds]
    frames[1] = rng.integers(-3, 4, size=(n, 3))       # some frames of small values
    frames[2] = frames[1] + rng.integers(-1, 2, size=(n, 3))
    data = encode_frames(frames, kinds, indptr, indices)

    dec = RangeDecoder(data)
    tables = reference.new_tables()
    prev = {INTRA: np.zeros((n, 3), np.int64), INTER: np.zeros((n, 3), np.int64)}
    for frame, kind in zip(frames, kinds):
        got = reference_residuals(dec, tables, kind, indptr, indices, prev[kind])
        assert np.array_equal(got, frame)
        prev[kind] = got
    assert dec.pos == len(data)

    model = ResidualModel()                 # the library's tables after the same frames
    bd = BitDecoder(data)
    prev = {INTRA: np.zeros((n, 3), np.int64), INTER: np.zeros((n, 3), np.int64)}
    for kind in kinds:
        prev[kind] = decode_residuals(bd, model, kind, indptr, indices, prev[kind])
    assert model.probs[INTRA][:, 0].tolist() == tables[reference.INTRA].p
    assert model.probs[INTER][:, 0].tolist() == tables[reference.INTER].p


def test_a_decoder_written_from_section_16_reads_the_stream_and_ends_with_the_same_state():
    rng = np.random.default_rng(8)
    n = 40
    indptr, indices = random_neighbours(n, rng)
    kinds = [INTRA, INTER, INTER, INTER]
    frames = [mixed_magnitudes((n, 3), rng) for _ in kinds]
    frames[1] = rng.integers(-80, 81, size=(n, 3))      # past the history's clamp of 64
    frames[2] = rng.integers(-3, 4, size=(n, 3))
    frames[3] = frames[2] + rng.integers(-1, 2, size=(n, 3))
    data = encode_frames(frames, kinds, indptr, indices, ADAPTIVE)

    dec = RangeDecoder(data)
    tables, history = reference.new_tables2(), reference.new_history(n)
    topo = SimpleNamespace(N=[[int(u) for u in indices[indptr[j]:indptr[j + 1]]] for j in range(n)])
    prev = np.zeros((n, 3), np.int64)
    for frame, kind in zip(frames, kinds):
        ref_kind = reference.INTRA if kind == INTRA else reference.INTER
        got = np.array(reference.residuals2(dec, tables, ref_kind, prev.tolist(), topo, history), dtype=np.int64)
        assert np.array_equal(got, frame)
        prev = got if kind == INTER else np.zeros_like(got)
    assert dec.pos == len(data)

    model = ResidualModel(ADAPTIVE)
    decode_frames(data, kinds, indptr, indices, n, ADAPTIVE)
    bd = BitDecoder(data)
    prev = np.zeros((n, 3), np.int64)
    for kind in kinds:
        got = decode_residuals(bd, model, kind, indptr, indices, prev)
        prev = got if kind == INTER else np.zeros_like(got)
    for kind, ref_kind in ((INTRA, reference.INTRA), (INTER, reference.INTER)):
        table = tables[ref_kind]
        assert unpack_two_rate(model.probs[kind][:, 0]).tolist() == [list(v) for v in zip(table.a, table.b, table.n)]
    assert model.history[0].tolist() == history[0] and model.history[1].tolist() == history[1]


def test_hand_worked_two_rate_cost_of_one_isolated_zero_vertex():
    """Section 16: K = 0, prev = 0, h = 0: the three zero flags use entry 45 * 6 + 0.
    (a, b, n) goes (32768, 32768, 0) -> (49152, 49152, 1) (rates 1/2) -> (53248, 53248, 2)
    (rates 1/4), so p = 2048, 3072, 3328."""
    zero = np.zeros((1, 3), np.int64)
    indptr, indices = np.array([0, 0]), np.zeros(0, np.int64)
    want = -(math.log2(2048 / 4096) + math.log2(3072 / 4096) + math.log2(3328 / 4096))
    model = ResidualModel(ADAPTIVE)
    assert residuals_cost(model, INTER, zero, indptr, indices, zero) == pytest.approx(want, rel=1e-12)
    encode_residuals(BitEncoder(), model, INTER, zero, indptr, indices, zero)
    assert unpack_two_rate(model.probs[INTER][270, 0]).tolist() == [53248 + (65536 - 53248) // 8] * 2 + [3]


def test_hand_worked_residual_history():
    """Section 16.3 by hand: H += 16 |clamp(v)| - H >> 2, G += 16 clamp(v) - G >> 2 (a floor
    shift), after each INTER component; INTRA frames leave them alone."""
    indptr, indices = np.array([0, 0]), np.zeros(0, np.int64)
    zero = np.zeros((1, 3), np.int64)
    model = ResidualModel(ADAPTIVE)
    enc = BitEncoder()
    encode_residuals(enc, model, INTRA, np.array([[5, 5, 5]]), indptr, indices, zero)
    assert model.history.tolist() == [[[0, 0, 0]], [[0, 0, 0]]]
    first = np.array([[100, -3, 0]])
    encode_residuals(enc, model, INTER, first, indptr, indices, zero)
    assert model.history.tolist() == [[[1024, 48, 0]], [[1024, -48, 0]]]
    encode_residuals(enc, model, INTER, np.array([[1, 1, -1]]), indptr, indices, first)
    # 1024 - 256 + 16; 48 - 12 + 16; 0 + 16 | 1024 - 256 + 16; -48 + 12 + 16; 0 - 16
    assert model.history.tolist() == [[[784, 52, 16]], [[784, -20, -16]]]
    encode_residuals(enc, model, INTER, np.array([[0, 0, 0]]), indptr, indices, first)
    assert model.history[1].tolist() == [[588, -15, -12]]   # -20 >> 2 = -5, -16 >> 2 = -4


# ------------------------------------------------------------------ round trips

@CODINGS
def test_round_trip_of_all_magnitudes_and_both_kinds_in_one_stream(coding):
    rng = np.random.default_rng(1)
    n = 300
    indptr, indices = random_neighbours(n, rng)
    kinds = [INTRA, INTER, INTER, INTER, INTRA, INTER]
    frames = [mixed_magnitudes((n, 3), rng) for _ in kinds]
    frames[2][:] = 0
    data = encode_frames(frames, kinds, indptr, indices, coding)
    for got, want in zip(decode_frames(data, kinds, indptr, indices, n, coding), frames):
        assert np.array_equal(got, want)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(
    st.just(n),
    st.lists(st.integers(-LIMIT, LIMIT), min_size=3 * n, max_size=3 * n),
    st.lists(st.integers(-LIMIT, LIMIT), min_size=3 * n, max_size=3 * n),
    st.integers(0, 2 ** 32), st.sampled_from([SECTION_8, ADAPTIVE]))))
def test_round_trip_of_arbitrary_values(case):
    n, values, previous, seed, coding = case
    indptr, indices = random_neighbours(n, np.random.default_rng(seed))
    r = np.array(values, dtype=np.int64).reshape(n, 3)
    prev = np.array(previous, dtype=np.int64).reshape(n, 3)
    enc = BitEncoder()
    encode_residuals(enc, ResidualModel(coding), INTER, r, indptr, indices, prev)
    encode_residuals(enc, ResidualModel(coding), INTER, prev, indptr, indices, r)
    dec = BitDecoder(enc.finish())
    got = decode_residuals(dec, ResidualModel(coding), INTER, indptr, indices, prev)
    assert np.array_equal(got, r)
    assert np.array_equal(decode_residuals(dec, ResidualModel(coding), INTER, indptr, indices, r), prev)


def order0_bits(frames: list[np.ndarray]) -> float:
    """Static order-0 entropy of each axis, summed: what a context-free coder could reach."""
    allr = np.concatenate(frames)
    total = 0.0
    for a in range(3):
        _, counts = np.unique(allr[:, a], return_counts=True)
        p = counts / counts.sum()
        total -= float((counts * np.log2(p)).sum())
    return total


@CODINGS
def test_smooth_motion_residuals_round_trip_and_beat_order0_entropy(coding):
    frames, indptr, indices = smooth_motion_residuals()
    n = len(indptr) - 1
    assert np.abs(np.concatenate(frames)).max() >= 2         # non-trivial data
    kinds = [INTER] * len(frames)
    data = encode_frames(frames, kinds, indptr, indices, coding)
    for got, want in zip(decode_frames(data, kinds, indptr, indices, n, coding), frames):
        assert np.array_equal(got, want)
    assert 8 * len(data) < 0.95 * order0_bits(frames)


def test_intra_and_inter_tables_are_independent():
    """Coding an INTRA frame does not change what an INTER frame costs, and vice versa."""
    frames, indptr, indices = smooth_motion_residuals(frames=3)
    key = np.random.default_rng(3).integers(-300, 301, size=frames[0].shape)
    zero = np.zeros_like(key)
    model = ResidualModel()
    inter_before = residuals_cost(model, INTER, frames[0], indptr, indices, zero)
    intra_before = residuals_cost(model, INTRA, key, indptr, indices, zero)
    encode_residuals(BitEncoder(), model, INTRA, key, indptr, indices, zero)
    assert residuals_cost(model, INTER, frames[0], indptr, indices, zero) == inter_before
    other = ResidualModel()
    encode_residuals(BitEncoder(), other, INTER, frames[0], indptr, indices, zero)
    assert residuals_cost(other, INTRA, key, indptr, indices, zero) == intra_before


# ---------------------------------------------------------------- costs

def test_hand_worked_cost_of_one_isolated_zero_vertex():
    """K = 0 and prev = 0: all three zero flags use entry ZERO + 45 (nb = 9, pb = 0).

    Its probability goes 2048 -> 2048 + 64 = 2112 -> 2112 + 62 = 2174, so the cost is
    -log2(2048/4096) - log2(2112/4096) - log2(2174/4096) bits.
    """
    zero = np.zeros((1, 3), np.int64)
    indptr, indices = np.array([0, 0]), np.zeros(0, np.int64)
    want = -(math.log2(2048 / 4096) + math.log2(2112 / 4096) + math.log2(2174 / 4096))
    got = residuals_cost(ResidualModel(), INTER, zero, indptr, indices, zero)
    assert got == pytest.approx(want, rel=1e-12)


def test_all_zero_frames_cost_far_less_than_one_bit_per_value():
    n = 2000
    indptr, indices = random_neighbours(n, np.random.default_rng(5))
    zero = np.zeros((n, 3), np.int64)
    enc = BitEncoder()
    model = ResidualModel()
    bits = 0.0
    for _ in range(3):
        bits += residuals_cost(model, INTER, zero, indptr, indices, zero)
        encode_residuals(enc, model, INTER, zero, indptr, indices, zero)
    assert bits < 0.02 * 3 * zero.size
    assert 8 * len(enc.finish()) < 0.02 * 3 * zero.size + 64


@CODINGS
def test_cost_estimate_is_within_one_percent_of_the_coded_size(coding):
    frames, indptr, indices = smooth_motion_residuals()
    enc = BitEncoder()
    model = ResidualModel(coding)
    prev = np.zeros_like(frames[0])
    estimate = 0.0
    for r in frames:
        estimate += residuals_cost(model, INTER, r, indptr, indices, prev)
        encode_residuals(enc, model, INTER, r, indptr, indices, prev)
        prev = r
    actual = 8 * len(enc.finish())
    assert abs(actual - estimate) < 0.01 * actual


@CODINGS
def test_cost_leaves_the_model_alone_and_copies_are_independent(coding):
    frames, indptr, indices = smooth_motion_residuals(frames=3)
    model = ResidualModel(coding)
    encode_residuals(BitEncoder(), model, INTER, frames[1], indptr, indices, np.zeros_like(frames[0]))
    before, history = model.probs.copy(), model.history.copy()
    residuals_cost(model, INTER, frames[0], indptr, indices, np.zeros_like(frames[0]))
    assert np.array_equal(model.probs, before) and np.array_equal(model.history, history)
    twin = model.copy()
    encode_residuals(BitEncoder(), twin, INTER, frames[0], indptr, indices, np.zeros_like(frames[0]))
    assert np.array_equal(model.probs, before) and np.array_equal(model.history, history)
    assert not np.array_equal(twin.probs, before)
    assert coding == SECTION_8 or not np.array_equal(twin.history, history)


# ------------------------------------------------------------ hostile input

@CODINGS
def test_every_truncation_is_reported_as_corrupt(coding):
    frames, indptr, indices = smooth_motion_residuals(n=12, frames=4)
    n = len(indptr) - 1
    kinds = [INTER] * len(frames)
    data = encode_frames(frames, kinds, indptr, indices, coding)
    for cut in range(len(data)):
        with pytest.raises(CorruptStreamError):
            decode_frames(data[:cut], kinds, indptr, indices, n, coding)


@settings(max_examples=150, deadline=None)
@given(st.binary(min_size=0, max_size=200), st.integers(0, 2 ** 32))
def test_garbage_decodes_to_valid_values_or_is_reported_as_corrupt(data, seed):
    n = 30
    indptr, indices = random_neighbours(n, np.random.default_rng(seed))
    try:
        out = decode_frames(data, [INTRA, INTER, INTER], indptr, indices, n)
    except CorruptStreamError:
        return
    for r in out:
        assert r.dtype == np.int64 and r.shape == (n, 3) and np.abs(r).max() <= MAX_MAGNITUDE


def crafted_stream(mantissa_bits: list[int] | None, prefix_ones: int) -> bytes:
    """One vertex, K = 0, prev = 0, x component only, coded by hand from the spec's entries.

    m = 9 * 5 + 0 = 45; the sign entry is SIGN + ((0 + 3) * 5 + 0 + 2) * 3 + 0 + 1 = 102
    (positive); lean = 0, so agree = 1 and the prefix entries are PREFIX + 136 * 16 + i.
    """
    enc = BitEncoder()
    P = new_probs(TABLE)
    enc.bit(P, ZERO + 45, 1)
    enc.bit(P, SIGN + 52, 0)
    for i in range(prefix_ones):
        enc.bit(P, PREFIX + 136 * 16 + min(i, 15), 1)
    if mantissa_bits is not None:
        n = prefix_ones + 1
        enc.bit(P, PREFIX + 136 * 16 + min(n - 1, 15), 0)
        base = MANTISSA + min(n - 2, 15) * 3
        enc.bit(P, base, mantissa_bits[0])
        enc.bit(P, base + 1 + mantissa_bits[0], mantissa_bits[1])
        enc.direct(int("".join(map(str, mantissa_bits[2:])), 2), n - 3)
    for _axis in range(2):                                   # y and z: zero, m = 45 too
        enc.bit(P, ZERO + 45, 0)
    return enc.finish()


def decode_one(data: bytes) -> np.ndarray:
    zero = np.zeros((1, 3), np.int64)
    indptr, indices = np.array([0, 0]), np.zeros(0, np.int64)
    return decode_residuals(BitDecoder(data), ResidualModel(), INTER, indptr, indices, zero)


def test_hand_crafted_largest_magnitude_decodes():
    assert decode_one(crafted_stream([0] * 47, 47)).tolist() == [[LIMIT, 0, 0]]


def test_hand_crafted_magnitude_above_the_limit_is_corrupt():
    with pytest.raises(CorruptStreamError):
        decode_one(crafted_stream([0] * 46 + [1], 47))


def test_hand_crafted_prefix_longer_than_48_is_corrupt():
    with pytest.raises(CorruptStreamError):
        decode_one(crafted_stream(None, 48) + bytes(64))


def test_values_beyond_the_limit_and_non_integers_are_encoding_errors():
    indptr, indices = np.array([0, 0]), np.zeros(0, np.int64)
    zero = np.zeros((1, 3), np.int64)
    for bad in (LIMIT + 1, -LIMIT - 1, np.iinfo(np.int64).min, np.iinfo(np.int64).max):
        r = np.array([[0, bad, 0]], dtype=np.int64)
        with pytest.raises(EncodingError):
            encode_residuals(BitEncoder(), ResidualModel(), INTER, r, indptr, indices, zero)
        with pytest.raises(EncodingError):
            residuals_cost(ResidualModel(), INTER, r, indptr, indices, zero)
        with pytest.raises(EncodingError):
            encode_residuals(BitEncoder(), ResidualModel(), INTER, zero, indptr, indices, r)
    huge = np.array([[0, 2 ** 64 - 1, 0]], dtype=np.uint64)
    with pytest.raises(EncodingError):
        encode_residuals(BitEncoder(), ResidualModel(), INTER, huge, indptr, indices, zero)
    with pytest.raises(EncodingError):
        encode_residuals(BitEncoder(), ResidualModel(), INTER, zero.astype(float), indptr, indices, zero)
    with pytest.raises(EncodingError):
        encode_residuals(BitEncoder(), ResidualModel(), 2, zero, indptr, indices, zero)


def test_neighbour_lists_must_name_earlier_ranks():
    indptr, indices = np.array([0, 0, 1]), np.array([1])      # rank 1 "after" itself
    zero = np.zeros((2, 3), np.int64)
    with pytest.raises(EncodingError):
        encode_residuals(BitEncoder(), ResidualModel(), INTER, zero, indptr, indices, zero)
    with pytest.raises(EncodingError):
        residuals_cost(ResidualModel(), INTER, zero, indptr, indices, zero)
    enc = BitEncoder()
    encode_residuals(enc, ResidualModel(), INTER, zero, np.array([0, 0, 0]), np.zeros(0, np.int64), zero)
    with pytest.raises(CorruptStreamError):
        decode_residuals(BitDecoder(enc.finish()), ResidualModel(), INTER, indptr, indices, zero)
