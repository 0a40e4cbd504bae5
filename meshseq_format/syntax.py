"""The stream's chunk syntax: the payload of each chunk, written by the encoder and
read (and checked) by the decoder.

Chunks (all but META are REQUIRED): HEAD sequence parameters; CONN connectivity; PRED
first-stage weight table; FIDX first frame of each segment; TOOL (1.1, only when a
frame uses a temporal prediction tool) how far back a frame's base may lie
(``temporal``); RESC (1.2, only when the residuals use section 16's adaptive coding,
``residuals``), empty; SHAP (1.2, only when a frame takes the low-rank base) the weights and
shapes of ``shapes``; ROTN (1.2, empty, only when a frame uses the rotation first stage)
(``rotation``); META name and sub-meshes (JSON); SEGM one per segment: a key frame and
the inter frames up to the next key frame, range coded with models reset at the
segment start, so decoding can begin at any segment.

Everything but explicit frame times is read without numpy, so that a stream's
description (``stream.inspect``, ``meshseq info``) costs no numpy import.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from itertools import accumulate
from typing import TYPE_CHECKING

from .bytesio import ByteReader, ByteWriter
from .errors import CorruptStreamError, LimitExceededError
from .model import DEFAULT_FPS, MAX_FACES, MAX_FRAMES, MAX_VERTICES, SubMesh
from .patterns import MASK_BITS, MAX_NEIGHBOURS, WEIGHT_BITS, WEIGHT_LIMIT
from .quantize import Grid
from .temporal import FrameMode, read_frame_modes, write_frame_modes

if TYPE_CHECKING:
    import numpy as np

    from .inter import WeightTable
    from .model import MeshSequence

#: A vertex-frame costs at least 1/MAX_EXPANSION byte; larger claims are refused unread.
MAX_EXPANSION = 4096
#: The largest 10-byte varuint, the only bound of an informative field (spec section 1).
MAX_INFORMATIVE = (1 << 70) - 1
TIME_FPS, TIME_EXPLICIT = 0, 1
KNOWN_CHUNKS = {b"HEAD", b"CONN", b"PRED", b"FIDX", b"TOOL", b"RESC", b"SHAP", b"ROTN", b"META", b"SEGM"}
#: Deepest nesting of arrays and objects a META payload may have (spec 3.5, section 12 limit).
MAX_META_DEPTH = 64
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_JSON_STEPS = [0] * 256
_JSON_STEPS[ord("[")] = _JSON_STEPS[ord("{")] = 1
_JSON_STEPS[ord("]")] = _JSON_STEPS[ord("}")] = -1
_JSON_NOT_BRACKETS = bytes(c for c in range(256) if not _JSON_STEPS[c])
_SUBMESH_REQUIRED = frozenset({"name", "vertex_start", "vertex_count", "face_start", "face_count"})
_SUBMESH_FIELDS = _SUBMESH_REQUIRED | {"mesh_name", "primitive"}


@dataclass(frozen=True)
class Header:
    n_vertices: int
    n_faces: int
    n_frames: int
    grid: Grid
    fps: float
    times: np.ndarray | None
    keyframe_interval: int


def write_head(h: Header) -> bytes:
    w = ByteWriter()
    w.varuint(h.n_vertices)
    w.varuint(h.n_faces)
    w.varuint(h.n_frames)
    w.u8(h.grid.bits)
    for value in h.grid.origin:
        w.f64(value)
    w.f64(h.grid.step)
    if h.times is None:
        w.u8(TIME_FPS)
        w.f64(h.fps)
    else:
        w.u8(TIME_EXPLICIT)
        for t in h.times:
            w.f64(float(t))
    w.varuint(h.keyframe_interval)
    return w.getvalue()


def read_head(payload: memoryview) -> Header:
    r = ByteReader(payload, "HEAD chunk")
    n_vertices = r.varuint(MAX_VERTICES, "vertex count")
    n_faces = r.varuint(MAX_FACES, "face count")
    n_frames = r.varuint(MAX_FRAMES, "frame count")
    if n_vertices == 0 or n_frames == 0:
        raise CorruptStreamError("HEAD chunk: a stream needs at least one vertex and one frame")
    bits = r.u8()
    if not 6 <= bits <= 16:
        raise CorruptStreamError(f"HEAD chunk: quantisation bits {bits} outside 6..16")
    origin = (r.f64(), r.f64(), r.f64())
    step = r.f64()
    if not all(map(math.isfinite, origin)) or not (math.isfinite(step) and step > 0):
        raise CorruptStreamError("HEAD chunk: grid origin/step must be finite with step > 0")
    if not Grid(origin, step, bits).within_float32():
        raise CorruptStreamError("HEAD chunk: the grid reaches beyond the float32 range")
    time_mode = r.u8()
    fps, times = DEFAULT_FPS, None
    if time_mode == TIME_FPS:
        fps = r.f64()
        if not (math.isfinite(fps) and fps > 0):
            raise CorruptStreamError("HEAD chunk: fps must be positive")
    elif time_mode == TIME_EXPLICIT:
        import numpy as np   # only here: the rest of a header reads without numpy

        times = np.frombuffer(r.take(8 * n_frames), dtype="<f8").astype(np.float64)
        if not np.isfinite(times).all() or np.any(np.diff(times) <= 0):
            raise CorruptStreamError("HEAD chunk: frame times must be finite and increasing")
        fps = float((n_frames - 1) / (times[-1] - times[0])) if n_frames > 1 else DEFAULT_FPS
    else:
        raise CorruptStreamError(f"HEAD chunk: unknown time mode {time_mode}")
    keyframe_interval = r.varuint(MAX_INFORMATIVE, "key-frame interval")  # informative: any varuint
    r.expect_end()
    return Header(n_vertices, n_faces, n_frames, Grid(origin, step, bits), fps, times, keyframe_interval)


def write_pred(table: WeightTable) -> bytes:
    w = ByteWriter()
    w.u8(WEIGHT_BITS)
    w.varuint(len(table.keys))
    for key, weights in zip(table.keys, table.weights):
        w.varuint(int(key >> MASK_BITS))
        w.varuint(int(key & ((1 << MASK_BITS) - 1)))
        for value in weights:
            w.svarint(int(value))
    return w.getvalue()


def read_pred(payload: memoryview, n_vertices: int) -> tuple[list[int], list[list[int]]]:
    """The pattern keys and their weights (``inter.WeightTable.from_lists`` makes the table)."""
    r = ByteReader(payload, "PRED chunk")
    if r.u8() != WEIGHT_BITS:
        raise CorruptStreamError(f"PRED chunk: weight precision must be {WEIGHT_BITS} bits")
    count = r.varuint(min(n_vertices, r.remaining), "pattern count")
    keys, weights = [], []
    for _ in range(count):
        k = r.varuint(MAX_NEIGHBOURS, "neighbour count")
        if k == 0:
            raise CorruptStreamError("PRED chunk: pattern with no neighbours")
        mask = r.varuint((1 << (k * (k - 1) // 2)) - 1, "pattern mask")
        keys.append((k << MASK_BITS) | mask)
        weights.append([r.svarint(WEIGHT_LIMIT, "weight") for _ in range(k)])
    r.expect_end()
    if any(b <= a for a, b in zip(keys, keys[1:])):
        raise CorruptStreamError("PRED chunk: pattern keys must be strictly increasing")
    return keys, weights


def write_fidx(starts: list[int]) -> bytes:
    w = ByteWriter()
    w.varuint(len(starts))
    for s in starts:
        w.varuint(s)
    return w.getvalue()


def read_fidx(payload: memoryview, n_frames: int) -> list[int]:
    r = ByteReader(payload, "FIDX chunk")
    count = r.varuint(n_frames, "segment count")
    starts = [r.varuint(n_frames - 1, "segment start") for _ in range(count)]
    r.expect_end()
    if not starts or starts[0] != 0 or any(b <= a for a, b in zip(starts, starts[1:])):
        raise CorruptStreamError("FIDX chunk: segment starts must begin at 0 and increase")
    return starts


def write_meta(seq: MeshSequence, submeshes: tuple[SubMesh, ...]) -> bytes:
    meta = {"name": seq.name, "submeshes": [sub.__dict__ for sub in submeshes]}
    return json.dumps(meta, separators=(",", ":"), sort_keys=True).encode("utf-8")


def _meta_depth(text: str) -> int:
    """Deepest nesting of arrays and objects in a JSON text (string contents skipped)."""
    brackets = _JSON_STRING.sub('""', text).encode("utf-8").translate(None, _JSON_NOT_BRACKETS)
    return max(accumulate(map(_JSON_STEPS.__getitem__, brackets), initial=0))


def _meta_number(value) -> int:
    """A META integer (spec 3.5): a JSON number whose binary64 value is an integer."""
    if type(value) is int:
        return value
    if type(value) is float and value.is_integer():
        return int(value)
    raise CorruptStreamError(f"META chunk: {value!r} is not an integer")


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def read_meta(payload: memoryview, n_vertices: int, n_faces: int) -> tuple[str, tuple[SubMesh, ...]]:
    """META (spec 3.5): strict UTF-8 JSON, at most MAX_META_DEPTH deep, typed fields."""
    try:
        text = bytes(payload).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CorruptStreamError(f"META chunk is not UTF-8: {exc}") from None
    if _meta_depth(text) > MAX_META_DEPTH:
        raise LimitExceededError(f"META chunk nests deeper than {MAX_META_DEPTH} levels")
    try:
        meta = json.loads(text, parse_constant=_refuse_constant,
                          parse_int=lambda token: int(token) if len(token) <= 4000 else float(token))
    except ValueError as exc:
        raise CorruptStreamError(f"META chunk is not JSON: {exc}") from None
    if not isinstance(meta, dict):
        raise CorruptStreamError("META chunk is not a JSON object")
    name, entries = meta.get("name", ""), meta.get("submeshes", [])
    if not isinstance(name, str) or not isinstance(entries, list):
        raise CorruptStreamError("META chunk: name must be a string and submeshes a list")
    subs = []
    for entry in entries:
        if not isinstance(entry, dict) or set(entry) - _SUBMESH_FIELDS or _SUBMESH_REQUIRED - set(entry):
            raise CorruptStreamError("META chunk: a sub-mesh lacks a field or has an unknown one")
        texts = (entry["name"], entry.get("mesh_name", ""))
        if not all(isinstance(t, str) for t in texts):
            raise CorruptStreamError("META chunk: sub-mesh names must be strings")
        numbers = {k: _meta_number(entry[k]) for k in ("vertex_start", "vertex_count", "face_start", "face_count")}
        sub = SubMesh(texts[0], mesh_name=texts[1], primitive=_meta_number(entry.get("primitive", 0)), **numbers)
        if (min(numbers.values()) < 0 or sub.vertex_start + sub.vertex_count > n_vertices
                or sub.face_start + sub.face_count > n_faces):
            raise CorruptStreamError(f"META chunk: sub-mesh {sub.name!r} lies outside the sequence")
        subs.append(sub)
    return name, tuple(subs)


#: The residual codings: section 8 (1.0), and section 16's adaptive one (1.2, with RESC).
SECTION_8, ADAPTIVE = 0, 1
RESIDUAL_CODING_NAMES = ("section 8", "adaptive")


def read_resc(payload: memoryview) -> None:
    """Check a RESC chunk (spec 16.1): its payload is empty."""
    if len(payload):
        raise CorruptStreamError(f"RESC chunk: payload of {len(payload)} bytes, must be empty")


def write_segment(start: int, stop: int, modes: list[FrameMode], coded: bytes, with_tools: bool) -> bytes:
    """A SEGM payload: first frame, frame count, each inter frame's mode (the 1.1 syntax
    when the stream has a TOOL chunk), the range-coded data."""
    w = ByteWriter()
    w.varuint(start)
    w.varuint(stop - start)
    write_frame_modes(w, modes, with_tools)
    w.raw(coded)
    return w.getvalue()


def read_segment(payload: memoryview, index: int, start: int, stop: int, n_frames: int,
                 references: int | None, low_rank: bool = False,
                 rotation: bool = False) -> tuple[ByteReader, list[FrameMode]]:
    """The reader positioned at a SEGM payload's range-coded data, and its frame modes,
    after checking its frame range against FIDX (``start``..``stop``); ``references`` is
    the TOOL chunk's R, or None without one; ``low_rank``: the stream has a SHAP chunk;
    ``rotation``: the stream holds ROTN."""
    r = ByteReader(payload, f"SEGM chunk {index}")
    if r.varuint(n_frames, "segment start") != start:
        raise CorruptStreamError(f"SEGM chunk {index}: start frame disagrees with FIDX")
    if r.varuint(n_frames, "segment length") != stop - start:
        raise CorruptStreamError(f"SEGM chunk {index}: frame count disagrees with FIDX")
    return r, read_frame_modes(r, stop - start - 1, references, f"SEGM chunk {index}", low_rank, rotation)


# ---------------------------------------------------------------- SHAP (spec 17.1)

MAX_SHAPES = 16
MAX_SHAPE_BITS = 8
MAX_WEIGHT_BITS = 16
#: |w[t][k]| <= 2^16; a weight's second difference lies within 4 times that.
SHAPE_WEIGHT_LIMIT = 1 << 16
SHAPE_DELTA_LIMIT = 1 << 18


@dataclass(frozen=True)
class ShapeHeader:
    """The SHAP fields before its range-coded string: the shapes' and the weights'
    fractional bits F and G, and every frame's K weights ``weights[t][k]``."""

    shape_bits: int
    weight_bits: int
    weights: tuple[tuple[int, ...], ...]

    @property
    def shape_count(self) -> int:
        return len(self.weights[0]) if self.weights else 0


def read_shape_header(payload: memoryview, n_frames: int) -> tuple[ShapeHeader, memoryview]:
    """SHAP's fields (spec 17.1) and its range-coded string; the weights are
    ``w[t] = d[t] + 2 w[t-1] - w[t-2]`` (``w[-1] = w[-2] = 0``), each within +-2^16."""
    r = ByteReader(payload, "SHAP chunk")
    k = r.varuint(MAX_SHAPES, "shape count")
    if k < 1:
        raise CorruptStreamError("SHAP chunk: shape count 0")
    shape_bits, weight_bits = r.u8(), r.u8()
    if shape_bits > MAX_SHAPE_BITS or weight_bits > MAX_WEIGHT_BITS:
        raise CorruptStreamError(f"SHAP chunk: fractional bits {shape_bits}, {weight_bits} beyond "
                                 f"{MAX_SHAPE_BITS}, {MAX_WEIGHT_BITS}")
    before, before2 = (0,) * k, (0,) * k
    weights = []
    for t in range(n_frames):
        row = tuple(r.svarint(SHAPE_DELTA_LIMIT, "weight difference") + 2 * b - b2
                    for b, b2 in zip(before, before2, strict=True))
        if any(abs(w) > SHAPE_WEIGHT_LIMIT for w in row):
            raise CorruptStreamError(f"SHAP chunk: frame {t} has a weight beyond 2^16 in magnitude")
        weights.append(row)
        before, before2 = row, before
    return ShapeHeader(shape_bits, weight_bits, tuple(weights)), r.rest()


def write_shape_header(w: ByteWriter, header: ShapeHeader) -> None:
    """SHAP's fields up to its range-coded string (spec 17.1)."""
    w.varuint(header.shape_count)
    w.u8(header.shape_bits)
    w.u8(header.weight_bits)
    before, before2 = (0,) * header.shape_count, (0,) * header.shape_count
    for row in header.weights:
        for value, b, b2 in zip(row, before, before2, strict=True):
            w.svarint(value - 2 * b + b2)
        before, before2 = row, before
