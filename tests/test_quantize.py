"""The quantisation grid: the decoder's fused dequantise-and-scatter gives the spec's
float32(origin + q * step), computed in binary64, bit for bit."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from meshseq_format.quantize import COORD_LIMIT, Grid


def spec_formula(grid: Grid, q: np.ndarray) -> np.ndarray:
    """Section 4 written out element by element with Python floats (binary64)."""
    return np.array([[np.float32(grid.origin[a] + float(int(v[a])) * grid.step) for a in range(3)] for v in q],
                    dtype=np.float32)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1e-9, 1e3), st.floats(-1e6, 1e6), st.integers(1, 40))
def test_dequantize_scatter_matches_the_spec_formula(seed, step, origin, n):
    rng = np.random.default_rng(seed)
    grid = Grid((origin, -origin / 3, origin * 7), step, 12)
    q_rank = rng.integers(-COORD_LIMIT, COORD_LIMIT + 1, size=(n, 3))
    order = rng.permutation(n)
    out = np.empty((n, 3), dtype=np.float32)
    grid.dequantize_scatter(q_rank, order, out)
    expected = np.empty_like(out)
    expected[order] = spec_formula(grid, q_rank)
    assert np.array_equal(out.view(np.uint32), expected.view(np.uint32))
    in_order = np.empty_like(q_rank)
    in_order[order] = q_rank
    assert np.array_equal(grid.dequantize(in_order).view(np.uint32), expected.view(np.uint32))
