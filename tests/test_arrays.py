"""The sort-based set operations agree with numpy's own on arbitrary integer arrays."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from meshseq_format.arrays import isin, unique, unique_rows

small_ints = st.integers(-5, 40)


@settings(max_examples=200, deadline=None)
@given(arrays(np.int64, st.integers(0, 60), elements=small_ints))
def test_unique_matches_numpy(keys):
    values, first, inverse, counts = np.unique(keys, return_index=True, return_inverse=True, return_counts=True)
    got = unique(keys)
    for ours, theirs in zip(got, (values, first, inverse, counts)):
        assert np.array_equal(ours, theirs)


@settings(max_examples=200, deadline=None)
@given(arrays(np.int64, st.tuples(st.integers(0, 40), st.integers(1, 4)), elements=st.integers(0, 3)))
def test_unique_rows_matches_numpy(rows):
    assert np.array_equal(unique_rows(rows), np.unique(rows, axis=0).reshape(-1, rows.shape[1]))


@settings(max_examples=200, deadline=None)
@given(arrays(np.int64, st.integers(0, 30), elements=small_ints),
       arrays(np.int64, st.integers(0, 30), elements=small_ints))
def test_isin_matches_numpy(values, keys):
    assert np.array_equal(isin(values, keys), np.isin(values, keys))
