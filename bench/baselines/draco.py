"""Draco (DracoPy) on every frame on its own: what a user without a sequence codec does.

Each frame is ``DracoPy.encode(frame, faces, quantization_bits=bits, compression_level)``
(edgebreaker); the stream is the frames' buffers, each length-prefixed.  Draco's own
quantisation spans each frame's bounding box with ``bits`` bits, close to meshseq's grid.
Draco reorders, merges and splits vertices: ``input_order`` recovers the correspondence
from a second encoding that carries each vertex's index as a generic attribute.
"""

from __future__ import annotations

import numpy as np

from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.model import MeshSequence

ID_ATTRIBUTE = 7


def encode(seq: MeshSequence, bits: int, level: int = 7) -> bytes:
    import DracoPy

    faces = seq.faces.astype(np.uint32)
    w = ByteWriter()
    w.varuint(seq.n_frames)
    for frame in seq.positions:
        buffer = DracoPy.encode(frame, faces, quantization_bits=bits, compression_level=level)
        w.varuint(len(buffer))
        w.raw(buffer)
    return w.getvalue()


def decode(data: bytes) -> list[np.ndarray]:
    """Each frame's decoded points, in Draco's vertex order."""
    import DracoPy

    r = ByteReader(data, "draco frames")
    return [np.asarray(DracoPy.decode(bytes(r.take(r.varuint()))).points) for _ in range(r.varuint())]


def input_order(seq: MeshSequence, frames: list[np.ndarray], bits: int, level: int = 7) -> np.ndarray:
    """The decoded frames as (T, V, 3) in the input's vertex order, through an untimed
    encoding per frame that tags each vertex with its index, checked to decode to the
    same point set as the measured one."""
    import DracoPy

    faces = seq.faces.astype(np.uint32)
    ids = np.arange(seq.n_vertices, dtype=np.uint32)[:, None]
    out = np.empty_like(seq.positions)
    for t, p in enumerate(seq.positions):
        mesh = DracoPy.decode(DracoPy.encode(p, faces, quantization_bits=bits, compression_level=level,
                                             generic_attributes={ID_ATTRIBUTE: ids}))
        order = np.asarray(mesh.get_attribute_by_unique_id(ID_ATTRIBUTE)["data"]).ravel().astype(np.int64)
        tagged = np.asarray(mesh.points)
        # Draco may split a vertex (edgebreaker on non-manifold parts): ids repeat, same point.
        if np.unique(order).size != seq.n_vertices or not np.array_equal(np.unique(tagged, axis=0),
                                                                         np.unique(frames[t], axis=0)):
            raise RuntimeError(f"Draco frame {t}: cannot match decoded vertices to the input")
        out[t, order] = tagged
    return out
