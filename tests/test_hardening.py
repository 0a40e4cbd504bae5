"""Hostile input: mutated streams raise only MeshseqError subclasses, quickly.

The mutations (conformance/mutate.py) mostly rebuild the container with recomputed
lengths, offsets and CRCs, so they reach the chunk parsers, the connectivity decoder
and the range-coded residuals instead of stopping at a checksum.  The long run of the
same target is ``python -m meshseq_conformance.fuzz``.
"""

from __future__ import annotations

import json
import random
import struct
import subprocess
import sys
import time
import tracemalloc
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import meshseq_format as ms
from meshseq_conformance import fuzz, make_cases, mutate as mutations
from meshseq_conformance.mutate import mutate
from meshseq_format import container

SEEDS = fuzz.seed_streams()
#: Per-input bound; the mutated streams are about 1 KB, and decode in milliseconds.
SECONDS_PER_INPUT = 2.0


@pytest.fixture(scope="module", autouse=True)
def warm_kernels():
    """Compile (or load) the numba kernels before any input is timed."""
    for data in SEEDS:
        fuzz.classify(data)


def refused_with_peak(decode, *raises_args, **raises_kwargs) -> int:
    """Run ``decode`` under ``pytest.raises(...)``; the peak of traced allocations meanwhile."""
    tracemalloc.start()
    try:
        with pytest.raises(*raises_args, **raises_kwargs):
            decode()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _decode_within_bound(data: bytes) -> None:
    start = time.perf_counter()
    try:
        fuzz.decode_everything(data)
    except ms.MeshseqError:
        pass
    seconds = time.perf_counter() - start
    assert seconds < SECONDS_PER_INPUT, f"{seconds:.2f} s for a {len(data)}-byte input"


@settings(max_examples=400, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.randoms(use_true_random=False), st.integers(0, len(SEEDS) - 1))
def test_mutated_streams_raise_only_library_errors(rnd, which):
    _decode_within_bound(mutate(SEEDS[which], rnd, SEEDS))


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.integers(0, len(SEEDS) - 1), st.sampled_from([b"HEAD", b"CONN", b"PRED", b"FIDX", b"SEGM"]),
       st.binary(max_size=64), st.integers(0, 2000))
def test_chunk_payload_replaced_by_junk_with_valid_crcs(which, ctype, junk, cut):
    """A whole payload of arbitrary bytes behind a correct CRC and length."""
    data = SEEDS[which]
    payload = make_cases.payload_of(data, ctype)
    _decode_within_bound(make_cases.replace_chunk(data, ctype, payload[:cut] + junk))


def test_fuzz_run_reports_its_outcomes():
    """A short differential run of the long-running harness, through its command line:
    the reference decoder accepts and refuses the same mutated streams, with the same hashes."""
    out = subprocess.run([sys.executable, "-m", "meshseq_conformance.fuzz", "--count", "150", "--seed", "3", "--json",
                          "--differential"],
                         capture_output=True, text=True, timeout=600, cwd=make_cases.ROOT.parent)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads(out.stdout)
    assert sum(summary["outcomes"].values()) == 150 and summary["findings"] == []
    assert summary["outcomes"].get("decoded", 0) > 0 and summary["outcomes"].get("corrupt", 0) > 0


def test_fuzz_run_without_allocation_tracing():
    """--no-alloc-trace: the same outcomes, and no allocation figure."""
    out = subprocess.run([sys.executable, "-m", "meshseq_conformance.fuzz", "--count", "40", "--seed", "3", "--json",
                          "--no-alloc-trace"], capture_output=True, text=True, timeout=600, cwd=make_cases.ROOT.parent)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads(out.stdout)
    assert sum(summary["outcomes"].values()) == 40 and summary["largest_allocation"]["bytes"] == 0


def test_biased_mutations_reach_varint_forms_and_chunk_boundaries():
    """The container mutations write HEAD varints overlong and beyond 2^64, and move
    chunk boundaries (a HEAD that grew or shrank by 1 to 4 bytes at its end)."""
    rng = random.Random(5)
    forms = set()
    for _ in range(400):
        chunks = [(t, f, bytes(p)) for t, f, p in make_cases.chunks_of(SEEDS[0])]
        head = chunks[0][2]
        (mutations._varint if rng.random() < 0.5 else mutations._boundary)(chunks, rng)
        new = chunks[0][2]
        if new == head:
            continue
        first = mutations._varint_starts(new, 0, 2)
        if len(first) == 2 and first[1] - first[0] > 1 and new[first[1] - 1] == 0:
            forms.add("overlong")
        if len(first) == 2 and first[1] - first[0] >= 10:
            forms.add("ten bytes or more")
        if new[:-4] == head[:len(new) - 4] and len(new) != len(head):
            forms.add("boundary moved")
    assert forms == {"overlong", "ten bytes or more", "boundary moved"}


def test_faces_sharing_one_edge_are_refused_before_the_quadratic_candidates():
    """4,000 fallback faces on one edge (a 37 kB stream, 19 s and 1.2 GB before the
    parallelogram work limit of spec 6): refused as limit, quickly and in little memory;
    the encoder refuses to write such a stream."""
    faces = [(0, 1, c) for c in range(2, 4002)]
    data = make_cases.stream(make_cases.Head(4002, len(faces), 1), make_cases.fallback_conn(faces, 4002),
                             [make_cases.varuints(0, 1) + bytes(4)])
    start = time.perf_counter()
    peak = refused_with_peak(lambda: ms.decode(data), ms.LimitExceededError)
    assert time.perf_counter() - start < 5 and peak < 32 << 20, peak
    with pytest.raises(ms.EncodingError, match="share edges"):
        ms.encode(ms.MeshSequence(np.zeros((1, 4002, 3), dtype=np.float32), np.array(faces)))


def test_face_count_within_the_limit_costs_no_memory_the_data_cannot_fill():
    """HEAD claims as many faces as a CONN chunk of its size may hold (4096 x (length +
    64) - 1): the decoder runs out of data, refusing it without allocating per face."""
    data = SEEDS[0]
    conn = make_cases.payload_of(data, b"CONN")
    hostile = make_cases.head_with_counts(data, faces=4096 * (len(conn) + 64) - 1)
    peak = refused_with_peak(lambda: ms.decode(hostile), ms.CorruptStreamError)
    assert peak < 32 << 20, peak


def test_a_chunk_length_past_the_end_is_refused():
    """A table entry whose length runs past the stream (table CRC recomputed)."""
    data = bytearray(SEEDS[0])
    count = struct.unpack_from("<I", data, 12)[0]
    struct.pack_into("<Q", data, container.HEADER_SIZE + 16, 1 << 40)
    end = container.table_size(count) - 4
    struct.pack_into("<I", data, end, zlib.crc32(bytes(data[:end])))
    with pytest.raises(ms.CorruptStreamError, match="truncated|follow"):
        ms.decode(bytes(data))


def test_segment_too_small_for_its_vertices_is_refused_before_the_connectivity():
    """Regression (fuzz seed 1, input 13805): HEAD claimed 2^20 + 1 vertices, within the
    whole-stream limit but not the SEGM one; the decoder built the connectivity and the
    topology for them (92 MB) before checking the segment.  Now the check comes first."""
    data = (make_cases.CASES / "one-frame" / "one-frame.msq").read_bytes()
    segm = make_cases.payload_of(data, b"SEGM")
    vertices = 4096 * (len(segm) + 64) + 1
    assert vertices <= 4096 * len(data)
    hostile = make_cases.head_with_counts(data, vertices=vertices)
    peak = refused_with_peak(lambda: ms.StreamDecoder(hostile), ms.LimitExceededError, match="SEGM")
    assert peak < 1 << 20, peak


def test_a_bad_weight_table_is_corrupt_even_when_no_frame_uses_it():
    """Regression (fuzz --differential, seed 6, input 431): a one-frame stream whose PRED
    has a pattern with k out of range decoded, because PRED was parsed only for the
    first inter frame; spec 3.3 makes the stream corrupt, and the reference refused it."""
    data = (make_cases.CASES / "one-frame" / "one-frame.msq").read_bytes()
    bad = make_cases.replace_chunk(data, b"PRED", bytes([12]) + make_cases.varuints(1, 9, 0) + bytes(9))
    with pytest.raises(ms.CorruptStreamError, match="neighbour count"):
        ms.decode(bad)
    with pytest.raises(ms.CorruptStreamError):
        ms.inspect(bad)


def test_unknown_optional_chunk_with_a_bad_crc_is_corrupt():
    """Regression (fuzz --differential, seed 7, input 2279): an unknown chunk without the
    REQUIRED bit was skipped unread, so its CRC went unchecked; spec 2: both CRCs must match."""
    chunks = make_cases.chunks_of(SEEDS[0])
    data = container.pack(chunks[:4] + [(b"XTRA", 0, b"optional")] + chunks[4:])
    lo, _hi = make_cases.span_of(data, b"XTRA")
    assert ms.decode(data).n_frames == ms.decode(SEEDS[0]).n_frames
    with pytest.raises(ms.CorruptStreamError, match="checksum"):
        ms.decode(data[:lo] + b"Y" + data[lo + 1:])


def test_keyframe_interval_is_informative_and_unbounded():
    """Regression (fuzz --differential, seed 7, input 83): HEAD's keyframe_interval has no
    range in spec 3.1, but the decoder refused values above 2^24."""
    data = SEEDS[0]
    head = make_cases.payload_of(data, b"HEAD")
    assert ms.StreamDecoder(data).header.keyframe_interval < 128      # so it is HEAD's last byte
    hostile = make_cases.replace_chunk(data, b"HEAD", head[:-1] + make_cases.varuints((1 << 70) - 1))
    assert ms.StreamDecoder(hostile).header.keyframe_interval == (1 << 70) - 1
    assert ms.decode(hostile).positions.tobytes() == ms.decode(data).positions.tobytes()


def test_claimed_frames_cost_no_memory_before_the_segments_are_read():
    """Regression (fuzz seed 1, input 32915, the run's largest allocation): HEAD claimed
    65,536 frames of 25 vertices (within the 4096-per-byte limit of a 754-byte stream) and
    decode() allocated their 19.7 MB output before reading the SEGM header that
    contradicts it.  Now every segment header is read first."""
    data = (make_cases.CASES / "one-frame" / "one-frame.msq").read_bytes()
    segm = make_cases.payload_of(data, b"SEGM")
    frames = 4096 * (len(segm) + 64) // ms.StreamDecoder(data).header.n_vertices   # all the one SEGM may hold
    fidx = make_cases.head_with_counts(data, frames=frames)
    peak = refused_with_peak(lambda: ms.decode(fidx), ms.CorruptStreamError, match="frame count disagrees")
    assert peak < 2 << 20, peak
