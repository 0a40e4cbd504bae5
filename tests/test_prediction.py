"""Topology, intra and inter predictors: hand-worked cases and round-trip properties."""

import numpy as np
import pytest
import trimesh
from scipy.optimize import minimize

from meshseq_format.inter import (MODE_NONE, MODE_SPATIAL, MODE_TEMPORAL, WEIGHT_ONE, first_stage, inter_reconstruct,
                                  mode_residuals)
from meshseq_format.intra import intra_reconstruct, intra_residuals
from meshseq_format.topology import MAX_NEIGHBOURS, build_topology
from meshseq_format.weight_search import MotionStatistics, lagrange_weights


def square():
    # 3---2
    # | / |
    # 0---1    faces (0,1,2) and (0,2,3), coded in index order
    return np.array([[0, 1, 2], [0, 2, 3]]), np.arange(4)


def test_square_neighbourhoods_and_parallelogram_by_hand():
    faces, order = square()
    topo = build_topology(faces, order)
    rows = [list(topo.nbr_indices[topo.nbr_indptr[j]:topo.nbr_indptr[j + 1]]) for j in range(4)]
    assert rows == [[], [0], [0, 1], [0, 2]]
    # rank 2's neighbours 0 and 1 are joined by an edge; rank 3's neighbours 0 and 2 too.
    assert list(topo.pattern_k) == [0, 1, 2, 2]
    assert list(topo.pattern_mask) == [0, 0, 1, 1]
    # only rank 3 has a parallelogram: across edge (0, 2) from vertex 1.
    assert list(np.diff(topo.par_indptr)) == [0, 0, 0, 1]
    assert topo.par_abc.tolist() == [[0, 2, 1]]
    q = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [1, 9, 2]])
    r = intra_residuals(q, topo)
    # rank 0 from (0,0,0); 1 from its one neighbour; 2 from the mean of 0 and 1 (5,0,0);
    # 3 from the parallelogram q0 + q2 - q1 = (0, 10, 0).
    assert r.tolist() == [[0, 0, 0], [10, 0, 0], [5, 10, 0], [1, -1, 2]]


def test_neighbourhood_keeps_the_most_recent_when_too_many():
    n = MAX_NEIGHBOURS + 3
    faces = np.array([[n, i, i + 1] for i in range(n - 1)])  # a fan around the last vertex
    topo = build_topology(faces, np.arange(n + 1))
    row = topo.nbr_indices[topo.nbr_indptr[n]:topo.nbr_indptr[n + 1]]
    assert list(row) == list(range(n - MAX_NEIGHBOURS, n))
    assert topo.pattern_k[n] == MAX_NEIGHBOURS
    # consecutive fan vertices are adjacent: pairs (0,1), (1,2), ... of the kept neighbours.
    mask, bit, expected = topo.pattern_mask[n], 0, 0
    for m in range(MAX_NEIGHBOURS):
        for k in range(m + 1, MAX_NEIGHBOURS):
            if k == m + 1:
                expected |= 1 << bit
            bit += 1
    assert mask == expected


def mesh_and_order(seed=0):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    faces = np.asarray(mesh.faces)
    order = np.random.default_rng(seed).permutation(len(mesh.vertices))
    return faces, order, np.asarray(mesh.vertices)


def test_intra_round_trip_any_order():
    faces, order, _ = mesh_and_order()
    topo = build_topology(faces, order)
    q = np.random.default_rng(1).integers(-5000, 5000, size=(len(order), 3))
    assert np.array_equal(intra_reconstruct(intra_residuals(q, topo), topo), q)


@pytest.mark.parametrize("mode", [MODE_NONE, MODE_TEMPORAL, MODE_SPATIAL])
@pytest.mark.parametrize("weights", ["lagrange", "fitted", "uniform"])
def test_inter_round_trip_each_mode(mode, weights):
    faces, order, verts = mesh_and_order(2)
    topo = build_topology(faces, order)
    rng = np.random.default_rng(3)
    base = np.round(verts[order] * 1000).astype(np.int64)
    frames = [base + np.round(np.sin(0.3 * t) * 40 * verts[order]).astype(np.int64)
              + rng.integers(-2, 3, size=base.shape) for t in range(4)]
    q = np.stack(frames)
    table = MotionStatistics(np.diff(q, axis=0), topo).table(weights)
    w_flat = table.per_neighbour(topo)
    prev_e = np.zeros_like(base)
    for t in range(1, len(q)):
        motion = q[t] - q[t - 1]
        errors = motion - first_stage(motion, topo, w_flat)
        r = mode_residuals(errors, prev_e, topo)[mode]
        q_dec, e_dec = inter_reconstruct(r, mode, q[t - 1], prev_e, topo, w_flat)
        assert np.array_equal(q_dec, q[t])
        assert np.array_equal(e_dec, errors)
        prev_e = errors


#: (K, mask, the neighbour pairs the mask marks as sharing an edge): mask bit i is the
#: i-th pair (m, n), m < n, in row order ((0, 1), (0, 2), ..., (1, 2), ...), worked by hand.
MASKED_PAIRS = [(2, 1, [(0, 1)]), (3, 0b101, [(0, 1), (1, 2)]), (3, 0b111, [(0, 1), (0, 2), (1, 2)]),
                (4, 0b100101, [(0, 1), (0, 3), (2, 3)]),
                (5, 0b1010010011, [(0, 1), (0, 2), (1, 2), (2, 3), (3, 4)])]


@pytest.mark.parametrize("k, mask, pairs", MASKED_PAIRS)
def test_lagrange_weights_match_a_direct_constrained_least_squares_solve(k, mask, pairs):
    alpha, beta, gamma = 5.0, 2.5, 1.2
    a = np.full((k, k), gamma)
    for m, n in pairs:
        a[m, n] = a[n, m] = beta
    np.fill_diagonal(a, alpha)
    solved = minimize(lambda w: w @ a @ w, np.full(k, 1.0 / k), method="SLSQP",
                      constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1}], tol=1e-14).x
    assert np.allclose(lagrange_weights(k, mask, alpha, beta, gamma), solved, atol=1e-6)


def test_fixed_point_weights_sum_to_one():
    faces, order, verts = mesh_and_order(4)
    topo = build_topology(faces, order)
    motion = np.random.default_rng(5).integers(-20, 20, size=(3, len(order), 3))
    for mode in ("lagrange", "fitted", "uniform"):
        table = MotionStatistics(motion, topo).table(mode)
        assert all(int(w.sum()) == WEIGHT_ONE for w in table.weights)


def test_uniform_weights_make_the_plain_rounded_mean():
    faces, order, _ = mesh_and_order(6)
    topo = build_topology(faces, order)
    motion = np.random.default_rng(7).integers(-100, 100, size=(len(order), 3))
    table = MotionStatistics(motion[None], topo).table("uniform")
    mhat = first_stage(motion, topo, table.per_neighbour(topo))
    for j in (5, 17, 40):
        nb = topo.nbr_indices[topo.nbr_indptr[j]:topo.nbr_indptr[j + 1]]
        if len(nb) in (1, 2, 4, 8):  # weights 4096/K are exact
            assert np.array_equal(mhat[j], np.floor(motion[nb].mean(axis=0) + 0.5).astype(np.int64))
