"""Metrics against hand-worked numbers and exact identities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meshseq_format.errors import InvalidSequenceError, MeshseqError
from meshseq_format.metrics import bpvf, kg_error, max_error, rms_error, snr_db
from meshseq_format.model import MeshSequence

# Two frames, three vertices.  Frame 0 is the unit basis, frame 1 twice it.
ORIGINAL = np.array([
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    [[2, 0, 0], [0, 2, 0], [0, 0, 2]],
], dtype=np.float64)
# Two errors: frame 0 vertex 0 off by (0.1, 0, 0), frame 1 vertex 2 off by (0, 0.2, 0).
DECODED = ORIGINAL.copy()
DECODED[0, 0] += (0.1, 0.0, 0.0)
DECODED[1, 2] += (0.0, 0.2, 0.0)

# Worked on paper:
#   sum |c|^2 = 3*1 + 3*4 = 15;  sum |c - c^|^2 = 0.01 + 0.04 = 0.05
#   SNR = 10 log10(15 / 0.05) = 10 log10(300)
#   per-frame means (1/3,1/3,1/3) and (2/3,2/3,2/3); each vertex of frame 0 lies
#   sqrt(2/3) from its mean -> spread 3*(2/3) = 2 in frame 0, 4*2 = 8 in frame 1, 10 total
#   KG = 100 sqrt(0.05 / 10) = 100 sqrt(0.005)
#   max = 0.2;  RMS = sqrt(0.05 / 6)


def test_snr_hand_worked():
    assert snr_db(ORIGINAL, DECODED) == pytest.approx(10 * math.log10(300), rel=1e-12)
    assert snr_db(ORIGINAL, DECODED) == pytest.approx(24.77121254719662, rel=1e-12)


def test_kg_hand_worked():
    assert kg_error(ORIGINAL, DECODED) == pytest.approx(100 * math.sqrt(0.005), rel=1e-12)
    assert kg_error(ORIGINAL, DECODED) == pytest.approx(7.0710678118654755, rel=1e-12)


def test_max_and_rms_hand_worked():
    assert max_error(ORIGINAL, DECODED) == pytest.approx(0.2, rel=1e-12)
    assert rms_error(ORIGINAL, DECODED) == pytest.approx(math.sqrt(0.05 / 6), rel=1e-12)


def test_bpvf_hand_worked():
    assert bpvf(1000, 100, 10) == 8.0
    assert bpvf(125, 10, 10) == 10.0
    assert bpvf(0, 5, 5) == 0.0


def test_identical_data():
    assert snr_db(ORIGINAL, ORIGINAL) == math.inf
    assert kg_error(ORIGINAL, ORIGINAL) == 0.0
    assert max_error(ORIGINAL, ORIGINAL) == 0.0
    assert rms_error(ORIGINAL, ORIGINAL) == 0.0


def test_snr_kg_identity_on_centred_data():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(5, 40, 3))
    a -= a.mean(axis=1, keepdims=True)
    b = a + rng.normal(scale=1e-3, size=a.shape)
    assert snr_db(a, b) == pytest.approx(20 * math.log10(100 / kg_error(a, b)), rel=1e-12)


def test_kg_ignores_per_frame_translation_snr_does_not():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(4, 30, 3))
    b = a + rng.normal(scale=1e-2, size=a.shape)
    shift = rng.normal(scale=50, size=(4, 1, 3))
    assert kg_error(a + shift, b + shift) == pytest.approx(kg_error(a, b), rel=1e-9)
    assert snr_db(a + shift, b + shift) > snr_db(a, b) + 20


def test_scale_invariance():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(3, 20, 3))
    b = a + rng.normal(scale=1e-2, size=a.shape)
    assert snr_db(7 * a, 7 * b) == pytest.approx(snr_db(a, b), rel=1e-12)
    assert kg_error(7 * a, 7 * b) == pytest.approx(kg_error(a, b), rel=1e-12)
    assert max_error(7 * a, 7 * b) == pytest.approx(7 * max_error(a, b), rel=1e-12)
    assert rms_error(7 * a, 7 * b) == pytest.approx(7 * rms_error(a, b), rel=1e-12)


def test_errors_are_vector_lengths():
    a = np.zeros((1, 2, 3))
    b = np.array([[[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]])
    assert max_error(a, b) == 5.0
    assert rms_error(a, b) == pytest.approx(math.sqrt(25 / 2))


def test_accepts_mesh_sequences_and_float32():
    faces = np.array([[0, 1, 2]])
    seq_a = MeshSequence(ORIGINAL.astype(np.float32), faces)
    seq_b = MeshSequence(DECODED.astype(np.float32), faces)
    assert snr_db(seq_a, seq_b) == pytest.approx(10 * math.log10(300), rel=1e-6)
    assert kg_error(seq_a, DECODED) == pytest.approx(100 * math.sqrt(0.005), rel=1e-6)


def test_float64_accumulation():
    # 1e-4 errors on coordinates near 1e4 lose everything in float32 arithmetic.
    a = np.full((2, 1000, 3), 1e4, dtype=np.float32)
    b = a.astype(np.float64) + 1e-4
    assert rms_error(a, b) == pytest.approx(math.sqrt(3) * 1e-4, rel=1e-6)


def test_degenerate_spread():
    a = np.ones((2, 3, 3))
    b = a + 0.5
    assert kg_error(a, b) == math.inf
    assert snr_db(np.zeros((1, 2, 3)), b[:1, :2]) == -math.inf


def test_shape_mismatch_raises():
    with pytest.raises(InvalidSequenceError):
        snr_db(ORIGINAL, ORIGINAL[:1])
    with pytest.raises(MeshseqError):
        kg_error(ORIGINAL, np.zeros((2, 3, 2)))


def test_bpvf_rejects_empty():
    with pytest.raises(InvalidSequenceError):
        bpvf(10, 0, 5)
    with pytest.raises(InvalidSequenceError):
        bpvf(-1, 5, 5)
