"""Coding-order neighbourhoods, derived identically by encoder and decoder (spec "Topology").

Everything here is a pure function of the decoded faces and the coding order of the
vertices (``Connectivity``).  Vertices are referred to by *rank* (position in the coding
order).  For rank j:

- ``nbr``: its prediction neighbourhood N(j): the ranks of its mesh neighbours that are
  coded before it, ascending; when there are more than ``MAX_NEIGHBOURS`` of them, only
  the ``MAX_NEIGHBOURS`` highest ranks (the most recently coded) are kept.
- ``pattern_key``: (K, mask): K = |N(j)| and bit p of mask tells whether the p-th pair
  (m, n), m < n, enumerated m-major, of N(j) is itself a mesh edge.  First-stage weights
  depend only on this key.
- parallelogram candidates: for each face whose highest-ranked vertex is j with other
  vertices a, b, and each other face on edge {a, b} whose third vertex c ranks below j:
  the triple (a, b, c) with a < b, each distinct triple once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import unique, unique_rows
from .kernels import njit
from .patterns import MAX_NEIGHBOURS


@dataclass(frozen=True, eq=False)
class Topology:
    """Rank-space structures used by the intra and inter predictors."""

    n_vertices: int
    nbr_indptr: np.ndarray     # (V+1,) int64
    nbr_indices: np.ndarray    # ranks, each row ascending and below its row's rank
    pattern_k: np.ndarray      # (V,) int64, K of each rank
    pattern_mask: np.ndarray   # (V,) int64
    par_indptr: np.ndarray     # (V+1,) int64
    par_abc: np.ndarray        # (n, 3) int64 ranks (a, b, c): prediction a + b - c


def _rank_edges(faces_rank: np.ndarray) -> np.ndarray:
    """Unique undirected edges (lo, hi) of the faces, lexicographically sorted."""
    e = np.concatenate([faces_rank[:, [0, 1]], faces_rank[:, [1, 2]], faces_rank[:, [2, 0]]])
    e = e[e[:, 0] != e[:, 1]]
    if len(e) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    lo, hi = np.minimum(e[:, 0], e[:, 1]), np.maximum(e[:, 0], e[:, 1])
    n = int(hi.max()) + 1  # ranks < 2^26, so lo * n + hi < 2^52
    keys = unique(lo * n + hi).values
    return np.stack([keys // n, keys % n], axis=1)


@njit(cache=True)
def _is_edge(adj_indptr, adj_indices, a, b):
    lo = adj_indptr[a]
    hi = adj_indptr[a + 1]
    while lo < hi:
        mid = (lo + hi) // 2
        if adj_indices[mid] < b:
            lo = mid + 1
        else:
            hi = mid
    return lo < adj_indptr[a + 1] and adj_indices[lo] == b


@njit(cache=True)
def _neighbourhoods(adj_indptr, adj_indices, n, max_k):
    counts = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        k = 0
        for p in range(adj_indptr[j], adj_indptr[j + 1]):
            if adj_indices[p] < j:
                k += 1
        counts[j + 1] = min(k, max_k)
    indptr = np.cumsum(counts)
    indices = np.empty(indptr[n], dtype=np.int64)
    pattern_k = np.zeros(n, dtype=np.int64)
    pattern_mask = np.zeros(n, dtype=np.int64)
    for j in range(n):
        start = indptr[j]
        k = indptr[j + 1] - start
        # adjacency rows are ascending: the earlier neighbours come first; keep the last k.
        earlier_end = adj_indptr[j]
        while earlier_end < adj_indptr[j + 1] and adj_indices[earlier_end] < j:
            earlier_end += 1
        for i in range(k):
            indices[start + i] = adj_indices[earlier_end - k + i]
        mask = 0
        bit = 0
        for m in range(k):
            for q in range(m + 1, k):
                if _is_edge(adj_indptr, adj_indices, indices[start + m], indices[start + q]):
                    mask |= 1 << bit
                bit += 1
        pattern_k[j] = k
        pattern_mask[j] = mask
    return indptr, indices, pattern_k, pattern_mask


@njit(cache=True)
def _parallelograms(faces_rank, edge_key_sorted, edge_opp_sorted, n):
    """Candidate triples per rank, as a CSR (see module docstring)."""
    n_faces = faces_rank.shape[0]
    owner = np.full(n_faces, -1, dtype=np.int64)
    for f in range(n_faces):
        x, y, z = faces_rank[f, 0], faces_rank[f, 1], faces_rank[f, 2]
        if x != y and y != z and z != x:
            owner[f] = max(x, max(y, z))
    cap = 0
    for f in range(n_faces):
        if owner[f] >= 0:
            cap += 4
    out_v = np.empty(cap, dtype=np.int64)
    out_a = np.empty(cap, dtype=np.int64)
    out_b = np.empty(cap, dtype=np.int64)
    out_c = np.empty(cap, dtype=np.int64)
    m = 0
    n_keys = edge_key_sorted.shape[0]
    for f in range(n_faces):
        v = owner[f]
        if v < 0:
            continue
        a = -1
        b = -1
        for i in range(3):
            w = faces_rank[f, i]
            if w != v:
                if a < 0:
                    a = w
                else:
                    b = w
        if a > b:
            a, b = b, a
        key = a * n + b
        lo = np.searchsorted(edge_key_sorted, key)
        p = lo
        while p < n_keys and edge_key_sorted[p] == key:
            c = edge_opp_sorted[p]
            if c < v and c != a and c != b:
                if m == out_v.shape[0]:
                    grow = max(16, 2 * m)
                    out_v = np.concatenate((out_v, np.empty(grow, dtype=np.int64)))
                    out_a = np.concatenate((out_a, np.empty(grow, dtype=np.int64)))
                    out_b = np.concatenate((out_b, np.empty(grow, dtype=np.int64)))
                    out_c = np.concatenate((out_c, np.empty(grow, dtype=np.int64)))
                out_v[m] = v
                out_a[m] = a
                out_b[m] = b
                out_c[m] = c
                m += 1
            p += 1
    return out_v[:m], out_a[:m], out_b[:m], out_c[:m]


def parallelogram_work(faces: np.ndarray) -> int:
    """Spec 6 (1.1 limit): the sum over edges of m(e)^2, where m(e) counts the proper
    faces (repeats included) with edge e among their sides.  It bounds the work of
    finding the parallelogram candidates, which is quadratic in the faces of one edge."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    proper = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])]
    if not len(proper):
        return 0
    sides = np.roll(proper, -1, axis=1)
    lo, hi = np.minimum(proper, sides).ravel(), np.maximum(proper, sides).ravel()
    counts = unique(lo * (int(hi.max()) + 1) + hi).counts.astype(np.int64)
    return int((counts * counts).sum())


def parallelogram_budget(n_vertices: int, n_faces: int) -> int:
    """The largest ``parallelogram_work`` a stream may have (spec section 12)."""
    return 16 * (n_vertices + n_faces) + 65536


def build_topology(faces: np.ndarray, order: np.ndarray) -> Topology:
    """Rank-space neighbourhoods, weight-pattern keys and parallelogram candidates."""
    n = len(order)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n, dtype=np.int64)
    faces_rank = rank[faces] if len(faces) else np.zeros((0, 3), dtype=np.int64)
    edges = _rank_edges(faces_rank)
    both = np.concatenate([edges, edges[:, ::-1]])
    both = both[np.lexsort((both[:, 1], both[:, 0]))]
    adj_indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(adj_indptr, both[:, 0] + 1, 1)
    adj_indptr = np.cumsum(adj_indptr)
    adj_indices = np.ascontiguousarray(both[:, 1])
    nbr_indptr, nbr_indices, pattern_k, pattern_mask = _neighbourhoods(adj_indptr, adj_indices, n, MAX_NEIGHBOURS)

    good = faces_rank[(faces_rank[:, 0] != faces_rank[:, 1]) & (faces_rank[:, 1] != faces_rank[:, 2])
                      & (faces_rank[:, 2] != faces_rank[:, 0])] if len(faces_rank) else faces_rank
    if len(good):
        lo = np.concatenate([np.minimum(good[:, 0], good[:, 1]), np.minimum(good[:, 1], good[:, 2]),
                             np.minimum(good[:, 2], good[:, 0])])
        hi = np.concatenate([np.maximum(good[:, 0], good[:, 1]), np.maximum(good[:, 1], good[:, 2]),
                             np.maximum(good[:, 2], good[:, 0])])
        opp = np.concatenate([good[:, 2], good[:, 0], good[:, 1]])
        keys = lo * n + hi
        sort = np.lexsort((opp, keys))
        pv, pa, pb, pc = _parallelograms(np.ascontiguousarray(good), keys[sort], opp[sort], n)
    else:
        pv = pa = pb = pc = np.zeros(0, dtype=np.int64)
    triples = unique_rows(np.stack([pv, pa, pb, pc], axis=1)) if len(pv) else np.zeros((0, 4), np.int64)
    par_indptr = np.zeros(n + 1, dtype=np.int64)
    np.add.at(par_indptr, triples[:, 0] + 1, 1)
    par_indptr = np.cumsum(par_indptr)
    return Topology(n, nbr_indptr, nbr_indices, pattern_k, pattern_mask, par_indptr,
                    np.ascontiguousarray(triples[:, 1:]))
