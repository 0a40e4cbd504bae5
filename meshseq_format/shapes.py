"""Version 1.2 low-rank base (spec section 17): a mean shape, K basis shapes and per-frame
weights, from which an inter frame may take its base.

The SHAP chunk holds K (1..16), the shapes' fractional bits F (0..8), the weights'
fractional bits G (0..16), every frame's K weights (``syntax.read_shape_header``) and
one range-coded string with the mean shape M and the shapes S_1..S_K, each coded as a
key frame (sections 8 and 9).  The base of an inter frame t with base kind LOWRANK is
``M + (sum_k w[t][k] S_k + half) >> (F + G)``, checked to lie within +-2^31.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bytesio import ByteWriter
from .errors import CorruptStreamError
from .intra import intra_reconstruct, intra_residuals
from .rangecoder import BitDecoder, BitEncoder
from .residuals import INTRA, ResidualModel, decode_residuals, encode_residuals
from .syntax import ShapeHeader, write_shape_header
from .topology import Topology

#: A low-rank base value beyond 2^31 in magnitude is corrupt.
BASE_LIMIT = 1 << 31


@dataclass(frozen=True)
class Shapes:
    """A decoded SHAP chunk: its header, the mean shape (V, 3) and the K shapes
    (K, V, 3), all by rank."""

    header: ShapeHeader
    mean: np.ndarray
    shapes: np.ndarray
    _weights: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_weights", np.array(self.header.weights, dtype=np.int64))

    def base(self, t: int) -> np.ndarray:
        """The low-rank base (V, 3) int64 of frame ``t`` (spec 17.2)."""
        shift = self.header.shape_bits + self.header.weight_bits
        total = np.tensordot(self._weights[t], self.shapes, axes=1)
        b = self.mean + ((total + ((1 << shift) >> 1)) >> shift)
        if np.abs(b).max(initial=0) > BASE_LIMIT:
            raise CorruptStreamError(f"SHAP chunk: frame {t}'s low-rank base leaves +-2^31")
        return b


def decode_shapes(header: ShapeHeader, coded: memoryview, topo: Topology) -> Shapes:
    """The mean and the K shapes from SHAP's range-coded string (each a key frame)."""
    dec = BitDecoder(np.frombuffer(bytes(coded), dtype=np.uint8))
    model = ResidualModel()
    zeros = np.zeros((topo.n_vertices, 3), dtype=np.int64)
    fields = [intra_reconstruct(decode_residuals(dec, model, INTRA, topo.nbr_indptr, topo.nbr_indices, zeros), topo)
              for _ in range(header.shape_count + 1)]
    dec.check()
    return Shapes(header, fields[0], np.stack(fields[1:]))


def write_shapes(shapes: Shapes, topo: Topology) -> bytes:
    """A SHAP payload (spec 17.1)."""
    w = ByteWriter()
    write_shape_header(w, shapes.header)
    enc = BitEncoder(capacity_decisions=8 * 3 * topo.n_vertices)
    model = ResidualModel()
    zeros = np.zeros((topo.n_vertices, 3), dtype=np.int64)
    for one in (shapes.mean, *shapes.shapes):
        encode_residuals(enc, model, INTRA, intra_residuals(one, topo), topo.nbr_indptr, topo.nbr_indices, zeros)
    w.raw(enc.finish())
    return w.getvalue()
