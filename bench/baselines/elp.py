"""Dynapack's space-time extended Lorenzo predictor (Ibarria and Rossignac 2003).

For vertex v with parallelogram candidates (u, w, s) over already coded vertices,

    p(v, t) = p(u,t) + p(w,t) - p(s,t) + (p(v,t-1) - (p(u,t-1) + p(w,t-1) - p(s,t-1))),

i.e. the previous position plus the parallelogram prediction of the frame-to-frame
displacement d(t) = p(t) - p(t-1).  It is applied on meshseq's grid with meshseq's
traversal and candidates: ``meshseq_format.intra`` predicts d(t) (the mean of the
candidates, rounded as the spec's key-frame predictor; the neighbour mean or the
previous rank where a vertex has none).  Frame 0 is predicted spatially (p(t-1) = 0).
Residuals are coded with meshseq's context-modelled range coder
(``meshseq_format.residuals``: INTRA tables for frame 0, INTER for the rest, the
previous frame's residuals as context) and connectivity with meshseq's coder, so the
difference to meshseq is the predictor alone.  Lossless on the grid.
"""

from __future__ import annotations

import numpy as np

from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.intra import intra_reconstruct, intra_residuals
from meshseq_format.model import MeshSequence
from meshseq_format.rangecoder import BitDecoder, BitEncoder
from meshseq_format.residuals import INTER, INTRA, ResidualModel, decode_residuals, encode_residuals
from meshseq_format.topology import build_topology

from .common import grid_positions, read_connectivity, read_header, write_connectivity, write_header


def encode(seq: MeshSequence, bits: int) -> bytes:
    grid, q = grid_positions(seq, bits)
    w = ByteWriter()
    write_header(w, seq, grid)
    connectivity = write_connectivity(w, seq)
    topo = build_topology(connectivity.faces, connectivity.order)
    q_rank = q[:, connectivity.order]
    enc = BitEncoder(capacity_decisions=8 * 3 * seq.n_vertices)
    model = ResidualModel()
    prev = np.zeros_like(q_rank[0])
    for t in range(seq.n_frames):
        delta = q_rank[t] - q_rank[t - 1] if t else q_rank[0]
        residuals = intra_residuals(delta, topo)
        encode_residuals(enc, model, INTER if t else INTRA, residuals, topo.nbr_indptr, topo.nbr_indices, prev)
        prev = residuals
    w.raw(enc.finish())
    return w.getvalue()


def decode(data: bytes) -> MeshSequence:
    r = ByteReader(data, "ELP stream")
    n_frames, n_vertices, n_faces, grid = read_header(r)
    connectivity = read_connectivity(r, n_vertices, n_faces)
    topo = build_topology(connectivity.faces, connectivity.order)
    dec = BitDecoder(bytes(r.take(r.remaining)))
    model = ResidualModel()
    prev = np.zeros((n_vertices, 3), dtype=np.int64)
    q = np.zeros_like(prev)
    positions = np.empty((n_frames, n_vertices, 3), dtype=np.float32)
    for t in range(n_frames):
        residuals = decode_residuals(dec, model, INTER if t else INTRA, topo.nbr_indptr, topo.nbr_indices, prev)
        q = q + intra_reconstruct(residuals, topo)
        positions[t, connectivity.order] = grid.dequantize(q)
        prev = residuals
    return MeshSequence(positions, connectivity.faces)
