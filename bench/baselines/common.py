"""What the baseline streams share: a small header (sizes and quantisation grid) and
meshseq's connectivity coder, so that baselines differ from meshseq only in geometry."""

from __future__ import annotations

import numpy as np

from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.connectivity import Connectivity, decode_connectivity
from meshseq_format.connectivity_encoder import encode_connectivity
from meshseq_format.model import MeshSequence
from meshseq_format.quantize import Grid


def write_header(w: ByteWriter, seq: MeshSequence, grid: Grid) -> None:
    """T, V, F as varints, then the grid (bits, origin, step)."""
    w.varuint(seq.n_frames)
    w.varuint(seq.n_vertices)
    w.varuint(seq.n_faces)
    w.u8(grid.bits)
    for value in (*grid.origin, grid.step):
        w.f64(value)


def read_header(r: ByteReader) -> tuple[int, int, int, Grid]:
    """(T, V, F, grid) as written by ``write_header``."""
    n_frames, n_vertices, n_faces = r.varuint(), r.varuint(), r.varuint()
    bits = r.u8()
    origin = (r.f64(), r.f64(), r.f64())
    return n_frames, n_vertices, n_faces, Grid(origin, r.f64(), bits)


def write_connectivity(w: ByteWriter, seq: MeshSequence) -> Connectivity:
    """meshseq's connectivity payload (canonical face order), length-prefixed."""
    payload, connectivity = encode_connectivity(seq.faces, seq.n_vertices, keep_face_order=False)
    w.varuint(len(payload))
    w.raw(payload)
    return connectivity


def read_connectivity(r: ByteReader, n_vertices: int, n_faces: int) -> Connectivity:
    return decode_connectivity(bytes(r.take(r.varuint())), n_vertices, n_faces)


def grid_positions(seq: MeshSequence, bits: int) -> tuple[Grid, np.ndarray]:
    """meshseq's grid for ``bits`` and the (T, V, 3) int64 grid coordinates."""
    grid = Grid.for_frame(seq.positions[0], bits)
    return grid, grid.quantize(seq.positions)
