"""The spec 1.2 low-rank base (section 17): the base formula against hand arithmetic,
morph-target sequences coded losslessly and smaller with it, never larger overall, and
the spec-literal reference decoder agreeing."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq_format as ms
from meshseq_conformance import make_cases
from meshseq_conformance.reference.decoder import decode as reference_decode
from meshseq_format.errors import CorruptStreamError
from meshseq_format.shapes import Shapes
from meshseq_format.syntax import ShapeHeader
from meshseq_format.temporal import LOWRANK


def test_base_is_the_spec_formula_by_hand():
    """b = M + (sum_k w[t][k] S_k + 2^(h-1)) >> h, with floor shifts of negative sums."""
    weights = ((3, -2), (-5, 7))
    mean = np.array([[10, -4, 0]], dtype=np.int64)
    shapes = np.array([[[5, -9, 1]], [[2, 3, -8]]], dtype=np.int64)
    low_rank = Shapes(ShapeHeader(shape_bits=1, weight_bits=2, weights=weights), mean, shapes)
    # frame 1, h = 3: sums -5*5+7*2 = -11, -5*-9+7*3 = 66, -5*1+7*-8 = -61; (+4) >> 3 = floor(-7/8),
    # floor(70/8), floor(-57/8) = -1, 8, -8.
    assert low_rank.base(1).tolist() == [[10 - 1, -4 + 8, 0 - 8]]
    huge = Shapes(ShapeHeader(0, 0, ((1 << 16,),)), np.zeros((1, 3), dtype=np.int64),
                  np.full((1, 1, 3), 1 << 16, dtype=np.int64))
    with pytest.raises(CorruptStreamError, match="2\\^31"):
        huge.base(0)


def _grid(seq: ms.MeshSequence, bits: int) -> np.ndarray:
    """The spec's quantisation (section 4) computed here, not by the codec."""
    p = seq.positions.astype(np.float64)
    origin = p[0].min(axis=0)
    step = (p[0].max(axis=0) - origin).max() / (2 ** bits - 1)
    return np.floor((p - origin) / step + 0.5).astype(np.int64)


@pytest.mark.parametrize("targets", [1, 2, 3])
def test_morph_targets_take_the_low_rank_base_losslessly(targets):
    grid_v, grid_f = make_cases.grid_mesh(8, 8)
    seq = make_cases.morph_sequence(grid_v, grid_f, 40, targets)
    # Section 8's residual coding both ways, so that the low-rank base alone makes the difference.
    data = ms.encode(seq, ms.EncodeOptions(bits=12, residual_coding="plain"))
    plain = ms.encode(seq, ms.EncodeOptions(bits=12, low_rank=False, residual_coding="plain"))
    decoder = ms.StreamDecoder(data)
    assert decoder.version == (1, 2) and decoder.shape_header.shape_count >= targets
    assert any(m.base == LOWRANK for m in decoder.segment_modes(0))
    assert len(data) < 0.8 * len(plain)
    expected = _grid(seq, 12)
    assert np.array_equal(np.stack(list(decoder.iter_grid_frames())), expected)
    assert np.array_equal(np.array(reference_decode(data)["grid_frames"]), expected)


def test_never_larger_than_without_it():
    """The stream with SHAP is kept only when smaller: a sequence that few shapes
    describe only roughly (a wave) and one they describe well, both ways."""
    grid_v, grid_f = make_cases.grid_mesh(6, 6)
    for seq in (make_cases.sequence(grid_v, grid_f, frames=30, amplitude=3),
                make_cases.morph_sequence(grid_v, grid_f, 30, 2)):
        for bits in (8, 12):
            with_tool = ms.encode(seq, ms.EncodeOptions(bits=bits))
            assert len(with_tool) <= len(ms.encode(seq, ms.EncodeOptions(bits=bits, low_rank=False)))
