"""Sort-based set operations on large integer arrays: what ``np.unique`` and ``np.isin``
give, several times faster.

numpy 2.x's ``np.unique`` is much slower than a plain sort on large int64 arrays (1.8 M
keys: 1.75 s against 0.24 s for a stable argsort on the development machine), and it
sits on the encoder's and decoder's per-vertex paths (edges, half-edges, components).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Unique(NamedTuple):
    values: np.ndarray    # the distinct keys, ascending
    first: np.ndarray     # index of each one's first occurrence
    inverse: np.ndarray   # for every key, the index of its value
    counts: np.ndarray    # occurrences of each value


def unique(keys: np.ndarray) -> Unique:
    """``np.unique(keys, return_index=True, return_inverse=True, return_counts=True)``
    for a 1-D integer array."""
    keys = np.asarray(keys)
    order = np.argsort(keys, kind="stable")
    ordered = keys[order]
    starts = np.ones(len(keys), dtype=bool)
    starts[1:] = ordered[1:] != ordered[:-1]
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(starts) - 1
    counts = np.diff(np.append(np.flatnonzero(starts), len(keys)))
    return Unique(ordered[starts], order[starts], inverse, counts)


def unique_rows(rows: np.ndarray) -> np.ndarray:
    """The distinct rows of an integer matrix in lexicographic order (``np.unique(rows, axis=0)``)."""
    if len(rows) == 0:
        return rows
    ordered = rows[np.lexsort(rows.T[::-1])]
    keep = np.ones(len(ordered), dtype=bool)
    keep[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    return ordered[keep]


def isin(values: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``np.isin(values, keys)`` for integer arrays."""
    values = np.asarray(values)
    ordered = np.sort(np.asarray(keys))
    if len(ordered) == 0:
        return np.zeros(values.shape, dtype=bool)
    at = np.minimum(np.searchsorted(ordered, values), len(ordered) - 1)
    return ordered[at] == values
