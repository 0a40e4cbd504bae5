"""Version 1.2 low-rank base (spec section 17): a mean shape, K basis shapes and per-frame
weights, from which an inter frame may take its base.

The SHAP chunk holds K (1..16), the shapes' fractional bits F (0..8), the weights'
fractional bits G (0..16), every frame's K weights (second differences, svarints) and
one range-coded string with the mean shape M and the shapes S_1..S_K, each coded as a
key frame (sections 8 and 9).  The base of an inter frame t with base kind LOWRANK is
``M + (sum_k w[t][k] S_k + half) >> (F + G)``, checked to lie within +-2^31.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bytesio import ByteReader, ByteWriter
from .errors import CorruptStreamError
from .intra import intra_reconstruct, intra_residuals
from .rangecoder import BitDecoder, BitEncoder
from .residuals import INTRA, ResidualModel, decode_residuals, encode_residuals
from .topology import Topology

MAX_SHAPES = 16
MAX_SHAPE_BITS = 8
MAX_WEIGHT_BITS = 16
#: |w[t][k]| <= 2^16; a weight's second difference lies within 4 times that.
WEIGHT_LIMIT = 1 << 16
DELTA_LIMIT = 1 << 18
#: A low-rank base value beyond 2^31 in magnitude is corrupt.
BASE_LIMIT = 1 << 31


@dataclass(frozen=True)
class ShapeHeader:
    """The SHAP fields before its range-coded string: K, F, G and the (T, K) weights."""

    shape_bits: int
    weight_bits: int
    weights: np.ndarray


@dataclass(frozen=True)
class Shapes:
    """A decoded SHAP chunk: the mean shape (V, 3), the K shapes (K, V, 3), all by rank."""

    header: ShapeHeader
    mean: np.ndarray
    shapes: np.ndarray

    def base(self, t: int) -> np.ndarray:
        """The low-rank base (V, 3) int64 of frame ``t`` (spec 17.2)."""
        h = self.header
        shift = h.shape_bits + h.weight_bits
        total = np.tensordot(h.weights[t], self.shapes, axes=1)
        b = self.mean + ((total + ((1 << shift) >> 1)) >> shift)
        if np.abs(b).max(initial=0) > BASE_LIMIT:
            raise CorruptStreamError(f"SHAP chunk: frame {t}'s low-rank base leaves +-2^31")
        return b


def _weights_from_deltas(deltas: np.ndarray) -> np.ndarray:
    """w[t] = d[t] + 2 w[t-1] - w[t-2] (w[-1] = w[-2] = 0), each within +-2^16."""
    weights = np.zeros_like(deltas)
    for t in range(len(deltas)):
        before = weights[t - 1] if t >= 1 else 0
        before2 = weights[t - 2] if t >= 2 else 0
        weights[t] = deltas[t] + 2 * before - before2
        if np.abs(weights[t]).max() > WEIGHT_LIMIT:
            raise CorruptStreamError(f"SHAP chunk: frame {t} has a weight beyond 2^16 in magnitude")
    return weights


def read_shape_header(payload: memoryview, n_frames: int) -> tuple[ShapeHeader, memoryview]:
    """SHAP's fields (spec 17.1) and its range-coded string."""
    r = ByteReader(payload, "SHAP chunk")
    k = r.varuint(MAX_SHAPES, "shape count")
    if k < 1:
        raise CorruptStreamError("SHAP chunk: shape count 0")
    shape_bits = r.u8()
    weight_bits = r.u8()
    if shape_bits > MAX_SHAPE_BITS or weight_bits > MAX_WEIGHT_BITS:
        raise CorruptStreamError(f"SHAP chunk: fractional bits {shape_bits}, {weight_bits} beyond "
                                 f"{MAX_SHAPE_BITS}, {MAX_WEIGHT_BITS}")
    deltas = np.array([[r.svarint(DELTA_LIMIT, "weight difference") for _ in range(k)] for _ in range(n_frames)],
                      dtype=np.int64).reshape(n_frames, k)
    return ShapeHeader(shape_bits, weight_bits, _weights_from_deltas(deltas)), r.rest()


def decode_shapes(header: ShapeHeader, coded: memoryview, topo: Topology) -> Shapes:
    """The mean and the K shapes from SHAP's range-coded string (each a key frame)."""
    dec = BitDecoder(np.frombuffer(bytes(coded), dtype=np.uint8))
    model = ResidualModel()
    zeros = np.zeros((topo.n_vertices, 3), dtype=np.int64)
    fields = []
    for _ in range(header.weights.shape[1] + 1):
        fields.append(intra_reconstruct(decode_residuals(dec, model, INTRA, topo.nbr_indptr, topo.nbr_indices,
                                                         zeros), topo))
    dec.check()
    return Shapes(header, fields[0], np.stack(fields[1:]))


def write_shapes(shapes: Shapes, topo: Topology) -> bytes:
    """A SHAP payload (spec 17.1)."""
    h = shapes.header
    w = ByteWriter()
    w.varuint(h.weights.shape[1])
    w.u8(h.shape_bits)
    w.u8(h.weight_bits)
    padded = np.concatenate([np.zeros((2, h.weights.shape[1]), dtype=np.int64), h.weights])
    for delta in (padded[2:] - 2 * padded[1:-1] + padded[:-2]).ravel():
        w.svarint(int(delta))
    enc = BitEncoder(capacity_decisions=8 * 3 * topo.n_vertices)
    model = ResidualModel()
    zeros = np.zeros((topo.n_vertices, 3), dtype=np.int64)
    for field in (shapes.mean, *shapes.shapes):
        encode_residuals(enc, model, INTRA, intra_residuals(field, topo), topo.nbr_indptr, topo.nbr_indices, zeros)
    w.raw(enc.finish())
    return w.getvalue()
