"""glTF 2.0 import (``.gltf`` with data-URI or external buffers, and ``.glb``) and export.

The triangle primitives of the default scene (or scene 0), in depth-first node order,
become one ``MeshSequence`` with a sub-mesh per primitive instance.  Every frame is the
evaluated pose of one animation: morph targets (POSITION deltas; weights from the mesh,
the node and animated ``weights`` channels), then skinning (joint world matrices times
inverse bind matrices, over every JOINTS_n/WEIGHTS_n set), or for unskinned meshes the
node's (animated) world transform.

Frame ``i`` lies at ``t_start + i / fps`` over the chosen animation's time range, with
``floor(duration * fps + 1e-9) + 1`` frames; without animations there is one frame at
t = 0.  Samplers: STEP, LINEAR (slerp for rotations) and CUBICSPLINE (Hermite, tangents
scaled by the key interval), clamped outside the key range.

The container and every accessor are checked (bounds against buffer views and buffers,
index ranges); a malformed file raises ``InputFormatError`` naming the file.

Export (``build``, ``save``) writes each sub-mesh as a primitive whose POSITION is
frame 0 with one morph target per further frame, and a STEP or LINEAR ``weights``
animation keyed at the frame times, so that any glTF player shows the frames.
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import os
import struct
import urllib.parse
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from meshseq_format.bytesio import read_file, write_atomically
from meshseq_format.errors import (InputFormatError, InvalidOptionsError, InvalidSequenceError, LimitExceededError,
                                   quoted)
from meshseq_format.limits import DEFAULT_LIMITS, Limits
from meshseq_format.model import DEFAULT_FPS, MeshSequence, Progress, SubMesh

from .registry import FormatSpec, register

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942

_COMPONENT_DTYPES = {
    5120: np.dtype("<i1"), 5121: np.dtype("<u1"), 5122: np.dtype("<i2"),
    5123: np.dtype("<u2"), 5125: np.dtype("<u4"), 5126: np.dtype("<f4"),
}
# Divisors for normalised integers (glTF 2.0 section 3.11 / KHR_mesh_quantization).
_NORMALISE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
_TYPE_SHAPES = {
    "SCALAR": (1, 1), "VEC2": (2, 1), "VEC3": (3, 1), "VEC4": (4, 1),
    "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4),
}
_TRIANGLES, _TRIANGLE_STRIP, _TRIANGLE_FAN = 4, 5, 6
#: Evaluation (sampled channels, node matrices, morph deltas, skinning, float64 positions)
#: may build this multiple of ``Limits.max_sequence_bytes`` in per-frame arrays.
EVALUATION_FACTOR = 4
# Required extensions without which the geometry cannot be read correctly.
_UNSUPPORTED_REQUIRED = ("KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression",
                         "MSQ_mesh_sequence_compression")  # the last: gltf_extension decodes it


def load(path: str | os.PathLike, *, fps: float | None = DEFAULT_FPS, animation: str | int | None = None,
         node: str | None = None, space: str = "world", progress: Progress | None = None,
         limits: Limits | None = None, resource_root: str | os.PathLike | None = None) -> MeshSequence:
    """Read a glTF 2.0 file as a mesh sequence.

    External buffers (relative ``uri``s) are read only from inside ``resource_root``
    (default: the asset's own folder), after percent-decoding and resolving ``..`` and
    symbolic links, only from regular files, and only their declared ``byteLength``.
    ``resource_root`` opts a trusted tree in (e.g. a folder of shared buffers above the
    asset's); absolute paths and URLs are always refused.  ``limits``: the resource
    policy (``meshseq_format.limits``).

    fps: sampling rate (None means ``DEFAULT_FPS``, 30).
    animation: name or index of the animation to sample; default the first.
    node: name of the one node whose mesh to read; default every mesh of the scene.
    space: "world" (node and joint transforms applied) or "local" (the mesh's own
        coordinates: morphing, and skinning expressed relative to the mesh node).
    progress: ``progress(done, total)`` is called as frames are evaluated.
    """
    source = os.fspath(path)
    fps = _check_sampling(fps, space)
    return _evaluate(_Document(source, limits, resource_root), fps, animation, node, space, progress)


@dataclass(frozen=True)
class Asset:
    """A glTF file read once: its JSON ``document``, the bytes of each of its
    ``buffers``, and its scene sampled over each animation (``animations[i]`` as
    ``load(path, animation=i, ...)`` gives it)."""

    document: dict
    buffers: list[bytes]
    animations: list[MeshSequence]


def read_asset(path: str | os.PathLike, *, fps: float | None = 30.0, space: str = "world",
               limits: Limits | None = None, resource_root: str | os.PathLike | None = None) -> Asset:
    """Read a glTF 2.0 file with every animation sampled, parsing it once; ``limits`` and
    ``resource_root`` confine and bound it as in ``load``."""
    source = os.fspath(path)
    fps = _check_sampling(fps, space)
    doc = _Document(source, limits, resource_root)
    count = len(doc.raw.get("animations") or [])
    animations = [_evaluate(doc, fps, i, None, space, None) for i in range(count)]
    return Asset(doc.raw, [doc.buffer(i) for i in range(len(doc.raw.get("buffers") or []))], animations)


def _check_sampling(fps: float | None, space: str) -> float:
    if fps is None:
        fps = DEFAULT_FPS
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InvalidOptionsError(f"fps must be a positive number, got {fps!r}")
    if space not in ("world", "local"):
        raise InvalidOptionsError(f"space must be 'world' or 'local', got {space!r}")
    return float(fps)


def _evaluate(doc: _Document, fps: float, animation, node: str | None, space: str,
              progress: Progress | None) -> MeshSequence:
    try:
        with np.errstate(all="ignore"):   # non-finite results are refused by MeshSequence
            return doc.sequence(fps, animation, node, space, progress)
    except InvalidSequenceError as err:
        raise InputFormatError(f"{doc.source}: {err}") from err
    except (TypeError, ValueError, KeyError, AttributeError, IndexError) as err:
        # a field of the wrong JSON type somewhere (e.g. a string where a list belongs)
        raise InputFormatError(f"{doc.source}: malformed glTF ({type(err).__name__}: {err})") from err


# --------------------------------------------------------------------------- container


def _read_container(source: str, limits: Limits) -> tuple[dict, bytes | None]:
    return parse_container(read_file(source, limits.max_input_bytes), source, limits)


def parse_container(data: bytes, source: str, limits: Limits | None = None) -> tuple[dict, bytes | None]:
    """The JSON document and GLB binary chunk (None for ``.gltf`` text) of a glTF file's
    bytes, checked (the JSON no deeper than ``limits.max_json_depth``); errors name ``source``."""
    if not data:
        raise InputFormatError(f"{source}: empty file")
    binary = None
    if data[:4] == _GLB_MAGIC:
        if len(data) < 12:
            raise InputFormatError(f"{source}: truncated GLB header ({len(data)} bytes)")
        version, length = struct.unpack_from("<II", data, 4)
        if version != 2:
            raise InputFormatError(f"{source}: GLB version {version}, only version 2 is supported")
        if length > len(data):
            raise InputFormatError(f"{source}: truncated GLB: header says {length} bytes, file has {len(data)}")
        if length < 20:
            raise InputFormatError(f"{source}: GLB of {length} bytes has no JSON chunk")
        chunks = []
        offset = 12
        while offset < length:
            if offset + 8 > length:
                raise InputFormatError(f"{source}: truncated GLB chunk header at byte {offset}")
            size, kind = struct.unpack_from("<II", data, offset)
            if offset + 8 + size > length:
                raise InputFormatError(f"{source}: truncated GLB: chunk at byte {offset} needs {size} bytes, "
                                       f"{length - offset - 8} remain")
            chunks.append((kind, data[offset + 8:offset + 8 + size]))
            offset += 8 + size
        if not chunks or chunks[0][0] != _CHUNK_JSON:
            raise InputFormatError(f"{source}: the first GLB chunk is not JSON")
        text = chunks[0][1]
        if len(chunks) > 1 and chunks[1][0] == _CHUNK_BIN:
            binary = chunks[1][1]
    else:
        text = data
    max_depth = (limits or DEFAULT_LIMITS).max_json_depth
    try:
        parsed = json.loads(text.decode("utf-8").rstrip(" \x00"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputFormatError(f"{source}: not valid glTF JSON ({err})") from err
    except RecursionError:
        raise LimitExceededError(f"{source}: glTF JSON nested deeper than {max_depth} levels") from None
    if _json_depth(parsed, max_depth) > max_depth:
        raise LimitExceededError(f"{source}: glTF JSON nested deeper than {max_depth} levels")
    if not isinstance(parsed, dict):
        raise InputFormatError(f"{source}: glTF JSON must be an object, got {type(parsed).__name__}")
    asset = parsed.get("asset")
    version = str(asset.get("version", "")) if isinstance(asset, dict) else ""
    if not version.startswith("2."):
        raise InputFormatError(f"{source}: glTF asset version {version or '(missing)'}, only 2.x is supported")
    return parsed, binary


def _json_depth(value, limit: int) -> int:
    """Nesting depth of a parsed JSON value (a scalar is 0), counted without recursion
    and no further than ``limit + 1``."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        children = item.values() if isinstance(item, dict) else item if isinstance(item, list) else None
        if children is None:
            continue
        deepest = max(deepest, depth)
        if depth > limit:
            break
        stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return deepest


def _get(obj, key, default=None):
    """An attribute of a pygltflib object (or a key of a plain dict)."""
    if obj is None:
        return default
    if isinstance(obj, dict):
        value = obj.get(key, default)
    else:
        value = getattr(obj, key, default)
    return default if value is None else value


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) -> (..., 3, 3) rotation matrices (normalised first)."""
    q = _normalise(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def _normalise(q: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(norm > 0, q / np.where(norm > 0, norm, 1), np.array([0.0, 0.0, 0.0, 1.0]))


def _slerp(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation of (N, 4) unit quaternions, u (N,)."""
    a, b = _normalise(a), _normalise(b)
    dot = np.sum(a * b, axis=-1)
    b = np.where(dot[:, None] < 0, -b, b)
    dot = np.abs(dot)
    u = u[:, None]
    close = dot > 0.9995
    theta = np.arccos(np.clip(dot, -1.0, 1.0))[:, None]
    sin = np.sin(theta)
    safe = np.where(close[:, None], 1.0, sin)
    wa = np.where(close[:, None], 1 - u, np.sin((1 - u) * theta) / safe)
    wb = np.where(close[:, None], u, np.sin(u * theta) / safe)
    return _normalise(wa * a + wb * b)


def sample(times: np.ndarray, keys: np.ndarray, values: np.ndarray, interpolation: str,
           rotation: bool = False) -> np.ndarray:
    """Evaluate a glTF sampler at ``times``: keys (n,), values (n, k) or, for
    CUBICSPLINE, (3n, k) as (in-tangent, value, out-tangent) triples.  Returns (len(times), k)."""
    times = np.asarray(times, dtype=np.float64)
    n = len(keys)
    cubic = interpolation == "CUBICSPLINE"
    if cubic:
        triples = values.reshape(n, 3, -1)
        in_tan, points, out_tan = triples[:, 0], triples[:, 1], triples[:, 2]
    else:
        points = values
    if n == 1:
        out = np.repeat(points[:1], len(times), axis=0)
        return _normalise(out) if rotation else out
    t = np.clip(times, keys[0], keys[-1])
    if interpolation == "STEP":
        idx = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, n - 1)
        out = points[idx]
        return _normalise(out) if rotation else out
    i = np.clip(np.searchsorted(keys, t, side="right") - 1, 0, n - 2)
    dt = keys[i + 1] - keys[i]
    u = np.where(dt > 0, (t - keys[i]) / np.where(dt > 0, dt, 1), 0.0)
    if cubic:
        s = u[:, None]
        s2, s3 = s * s, s * s * s
        out = ((2 * s3 - 3 * s2 + 1) * points[i] + (s3 - 2 * s2 + s) * dt[:, None] * out_tan[i]
               + (-2 * s3 + 3 * s2) * points[i + 1] + (s3 - s2) * dt[:, None] * in_tan[i + 1])
        return _normalise(out) if rotation else out
    if rotation:
        return _slerp(points[i], points[i + 1], u)
    return points[i] + u[:, None] * (points[i + 1] - points[i])


# --------------------------------------------------------------------------- document


class _Document:
    def __init__(self, source: str, limits: Limits | None = None, resource_root: str | os.PathLike | None = None):
        self.source = source
        self.limits = limits = limits or DEFAULT_LIMITS
        self.folder = os.path.realpath(os.path.dirname(os.path.abspath(source)))
        self.resource_root = os.path.realpath(resource_root) if resource_root is not None else self.folder
        self._input_bytes = 0      # of external buffers and data URIs, read so far
        self._reserved = 0         # bytes of per-frame arrays evaluation has built so far
        import pygltflib   # here, not at the top: it costs 0.1-0.3 s, which commands that read no glTF skip

        parsed, self.binary = _read_container(source, limits)
        self.raw = parsed  # pygltflib's Node has no ``weights``; read those from the JSON
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # dataclasses_json type notes
                self.gltf = pygltflib.GLTF2.from_dict(parsed)
        except Exception as err:  # pygltflib raises whatever its schema decoding hits
            raise InputFormatError(f"{source}: malformed glTF document ({type(err).__name__}: {err})") from err
        required = parsed.get("extensionsRequired") or []
        unsupported = [e for e in required if e in _UNSUPPORTED_REQUIRED]
        if unsupported:
            raise self.fail(f"requires unsupported extension(s) {', '.join(unsupported)}")
        if "EXT_mesh_gpu_instancing" in (parsed.get("extensionsUsed") or []):
            warnings.warn(f"{source}: EXT_mesh_gpu_instancing is ignored (one copy per node)", stacklevel=3)
        self._buffers: dict[int, bytes] = {}
        self._accessors: dict[int, np.ndarray] = {}

    def fail(self, message: str) -> InputFormatError:
        return InputFormatError(f"{self.source}: {message}")

    def item(self, kind: str, index) -> object:
        items = getattr(self.gltf, kind) or []
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise self.fail(f"{kind}[{index}] does not exist ({len(items)} defined)")
        return items[index]

    # ----------------------------------------------------------------- buffers

    def buffer(self, index: int) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buf = self.item("buffers", index)
        uri = _get(buf, "uri")
        length = _get(buf, "byteLength", 0)
        if not isinstance(length, int) or isinstance(length, bool) or length < 0:
            raise self.fail(f"buffers[{index}]: bad byteLength {length!r}")
        if uri is None:
            if self.binary is None:
                raise self.fail(f"buffers[{index}] has no uri and the file has no GLB binary chunk")
            data = self.binary
        elif not isinstance(uri, str):
            raise self.fail(f"buffers[{index}]: uri must be a string")
        else:
            self._input_bytes += length
            self.limits.check_input(self._input_bytes, f"{self.source}: buffers[{index}]")
            if uri.startswith("data:"):
                data = self._data_uri(uri, length, index)
            else:
                data = read_file(self.resource(uri, f"buffers[{index}]"), length,
                                 f"{self.source}: buffers[{index}]: external buffer {quoted(uri)}", prefix=True)
        if len(data) < length:
            raise self.fail(f"buffers[{index}] holds {len(data)} bytes, byteLength says {length} (truncated?)")
        self._buffers[index] = data
        return data

    def _data_uri(self, uri: str, length: int, index: int) -> bytes:
        """A base64 data URI's bytes; its text may be no longer than ``length`` needs."""
        header, sep, payload = uri.partition(",")
        if not sep or not header.endswith(";base64"):
            raise self.fail(f"buffers[{index}]: only base64 data URIs are supported")
        if len(payload) > 4 * (length // 3 + 1) + 4 + payload.count("\n") + payload.count("\r"):
            raise self.fail(f"buffers[{index}]: data URI of {len(payload):,} characters, more than "
                            f"byteLength {length:,} needs")
        try:
            return base64.b64decode(payload, validate=False)[:length]
        except (binascii.Error, ValueError) as err:
            raise self.fail(f"buffers[{index}]: bad base64 data URI ({err})") from err

    def resource(self, uri: str, label: str) -> str:
        """The path of an external resource ``uri``: relative to the asset's folder and,
        resolved (percent-encoding, ``..``, symbolic links), inside ``resource_root``."""
        if urllib.parse.urlsplit(uri).scheme or uri.startswith(("/", "\\")):
            raise self.fail(f"{label}: uri {quoted(uri)} is not a relative reference; only files in the "
                            f"asset's folder are read")
        relative = urllib.parse.unquote(uri)
        if "\x00" in relative or os.path.isabs(relative):
            raise self.fail(f"{label}: uri {quoted(uri)} is not a relative file name")
        target = os.path.realpath(os.path.join(self.folder, relative))
        if os.path.commonpath([self.resource_root, target]) != self.resource_root:
            where = "the asset's folder" if self.resource_root == self.folder else "the resource root"
            raise self.fail(f"{label}: uri {quoted(uri)} resolves outside {where} {self.resource_root}; "
                            f"refused (resource_root= trusts a wider tree)")
        return target

    def reserve(self, nbytes: int, what: str) -> None:
        """Account for a per-frame array of ``nbytes`` before building it: evaluation may
        build EVALUATION_FACTOR x ``limits.max_sequence_bytes`` in all."""
        self._reserved += nbytes
        budget = EVALUATION_FACTOR * self.limits.max_sequence_bytes
        if self._reserved > budget:
            raise LimitExceededError(
                f"{self.source}: evaluating {what} would take more than {budget / (1 << 20):,.0f} MiB "
                f"({EVALUATION_FACTOR} x Limits.max_sequence_bytes; raise it for trusted data)")

    def view(self, index: int) -> tuple[bytes, int, int, int | None]:
        """(buffer data, view start, view length, byteStride) with the view checked."""
        bv = self.item("bufferViews", index)
        data = self.buffer(_get(bv, "buffer"))
        start = _get(bv, "byteOffset", 0)
        length = _get(bv, "byteLength")
        if not isinstance(length, int) or not isinstance(start, int) or start < 0 or length < 0:
            raise self.fail(f"bufferViews[{index}]: bad byteOffset/byteLength")
        if start + length > len(data):
            raise self.fail(f"bufferViews[{index}] spans bytes {start}..{start + length} "
                            f"but its buffer has {len(data)}")
        return data, start, length, _get(bv, "byteStride")

    # ----------------------------------------------------------------- accessors

    def _raw(self, label: str, view_index: int, offset: int, count: int, ctype: int, type_: str,
             stride: int | None = None) -> np.ndarray:
        """(count, rows*cols) array of raw components from a buffer view, bounds-checked."""
        dtype = _COMPONENT_DTYPES[ctype]
        rows, cols = _TYPE_SHAPES[type_]
        size = dtype.itemsize
        column_bytes = rows * size
        if cols > 1:  # matrix columns start on 4-byte boundaries
            column_bytes = (column_bytes + 3) // 4 * 4
        element = column_bytes * cols if cols > 1 else rows * size
        data, start, length, view_stride = self.view(view_index)
        if stride is None:
            stride = view_stride if view_stride else element
        if not isinstance(offset, int) or offset < 0:
            raise self.fail(f"{label}: bad byteOffset {offset!r}")
        if stride < element:
            raise self.fail(f"{label}: byteStride {stride} is smaller than the element size {element}")
        if count and offset + (count - 1) * stride + element > length:
            raise self.fail(f"{label}: {count} elements of {element} bytes (stride {stride}) from offset "
                            f"{offset} overrun bufferViews[{view_index}] ({length} bytes)")
        if count == 0:
            return np.zeros((0, rows * cols), dtype=dtype)
        base = np.frombuffer(data, dtype=np.uint8, count=length, offset=start)
        columns = []
        for c in range(cols):
            columns.append(np.ndarray((count, rows), dtype=dtype, buffer=base.data,
                                      offset=offset + c * column_bytes, strides=(stride, size)))
        return np.concatenate(columns, axis=1) if cols > 1 else columns[0].copy()

    def accessor(self, index: int) -> np.ndarray:
        """Accessor ``index`` as (count, components) float64 (normalised ints mapped to [-1, 1]/[0, 1]),
        or int64 for non-normalised integer accessors."""
        if index in self._accessors:
            return self._accessors[index]
        acc = self.item("accessors", index)
        label = f"accessors[{index}]"
        ctype = _get(acc, "componentType")
        type_ = _get(acc, "type")
        count = _get(acc, "count")
        if ctype not in _COMPONENT_DTYPES:
            raise self.fail(f"{label}: unknown componentType {ctype!r}")
        if type_ not in _TYPE_SHAPES:
            raise self.fail(f"{label}: unknown type {type_!r}")
        if not isinstance(count, int) or count < 0:
            raise self.fail(f"{label}: bad count {count!r}")
        rows, cols = _TYPE_SHAPES[type_]
        normalized = bool(_get(acc, "normalized", False))
        view = _get(acc, "bufferView")
        if view is None:   # all zeros (before sparse values): nothing bounds count but the limits
            self.reserve(8 * count * rows * cols, label)
            raw = np.zeros((count, rows * cols), dtype=_COMPONENT_DTYPES[ctype])
        else:
            raw = self._raw(label, view, _get(acc, "byteOffset", 0), count, ctype, type_)
        sparse = _get(acc, "sparse")
        if sparse is not None:
            raw = raw.copy()
            n = _get(sparse, "count")
            idx_info, val_info = _get(sparse, "indices"), _get(sparse, "values")
            if not isinstance(n, int) or n < 1 or idx_info is None or val_info is None:
                raise self.fail(f"{label}: malformed sparse block")
            ictype = _get(idx_info, "componentType")
            if ictype not in (5121, 5123, 5125):
                raise self.fail(f"{label}: sparse indices componentType {ictype!r} is not unsigned")
            indices = self._raw(f"{label}.sparse.indices", _get(idx_info, "bufferView"),
                                _get(idx_info, "byteOffset", 0), n, ictype, "SCALAR",
                                stride=_COMPONENT_DTYPES[ictype].itemsize)[:, 0].astype(np.int64)
            rows_, cols_ = _TYPE_SHAPES[type_]
            values = self._raw(f"{label}.sparse.values", _get(val_info, "bufferView"),
                               _get(val_info, "byteOffset", 0), n, ctype, type_,
                               stride=_element_size(ctype, type_))
            if indices.size and (indices.min() < 0 or indices.max() >= count):
                raise self.fail(f"{label}: sparse index {int(indices.max())} outside 0..{count - 1}")
            raw[indices] = values
        if ctype == 5126:
            out = raw.astype(np.float64)
        elif normalized:
            out = np.maximum(raw.astype(np.float64) / _NORMALISE.get(ctype, 1.0), -1.0)
            if ctype == 5125:
                raise self.fail(f"{label}: normalized UNSIGNED_INT is not allowed")
        else:
            out = raw.astype(np.int64)
        self._accessors[index] = out
        return out

    def floats(self, index: int, width: int, what: str) -> np.ndarray:
        data = self.accessor(index)
        if data.shape[1] != width:
            raise self.fail(f"{what}: accessors[{index}] has {data.shape[1]} components, expected {width}")
        return data.astype(np.float64)

    # ----------------------------------------------------------------- scene graph

    def scene_roots(self) -> list[int]:
        scenes = self.gltf.scenes or []
        chosen = self.gltf.scene if self.gltf.scene is not None else 0
        if not scenes:
            raise self.fail("the file has no scenes")
        return list(_get(self.item("scenes", chosen), "nodes", []))

    def parents(self) -> dict[int, int]:
        parents: dict[int, int] = {}
        for i, n in enumerate(self.gltf.nodes or []):
            for c in _get(n, "children", []):
                self.item("nodes", c)
                if c in parents:
                    raise self.fail(f"nodes[{c}] has two parents")
                parents[c] = i
        return parents

    def depth_first(self, roots: list[int]) -> list[int]:
        order, seen = [], set()
        stack = list(reversed(roots))
        while stack:
            i = stack.pop()
            if i in seen:
                raise self.fail(f"nodes[{i}] appears twice in the scene hierarchy (cycle?)")
            seen.add(i)
            order.append(i)
            stack.extend(reversed(_get(self.item("nodes", i), "children", [])))
        return order

    # ----------------------------------------------------------------- animation

    def pick_animation(self, animation) -> int | None:
        anims = self.gltf.animations or []
        if animation is None:
            return 0 if anims else None
        if isinstance(animation, int) and not isinstance(animation, bool):
            if not 0 <= animation < len(anims):
                raise self.fail(f"no animation {animation} ({len(anims)} defined)")
            return animation
        names = [a.name for a in anims]
        if animation not in names:
            raise self.fail(f"no animation named {animation!r} (have: {', '.join(map(repr, names)) or 'none'})")
        return names.index(animation)

    def channels(self, index: int | None) -> list[tuple[int, str, np.ndarray, np.ndarray, str]]:
        """(node, path, keys, values, interpolation) of each usable channel."""
        if index is None:
            return []
        anim = self.gltf.animations[index]
        samplers = _get(anim, "samplers", [])
        out = []
        for c, ch in enumerate(_get(anim, "channels", [])):
            target = _get(ch, "target")
            node, path = _get(target, "node"), _get(target, "path")
            if node is None or path not in ("translation", "rotation", "scale", "weights"):
                continue
            self.item("nodes", node)
            s = _get(ch, "sampler")
            if not isinstance(s, int) or not 0 <= s < len(samplers):
                raise self.fail(f"animations[{index}].channels[{c}]: sampler {s!r} does not exist")
            sampler = samplers[s]
            interpolation = _get(sampler, "interpolation", "LINEAR")
            if interpolation not in ("LINEAR", "STEP", "CUBICSPLINE"):
                raise self.fail(f"animations[{index}].samplers[{s}]: unknown interpolation {interpolation!r}")
            keys = self.floats(_get(sampler, "input"), 1, f"animations[{index}].samplers[{s}].input")[:, 0]
            if len(keys) == 0 or not np.all(np.isfinite(keys)) or np.any(np.diff(keys) < 0):
                raise self.fail(f"animations[{index}].samplers[{s}]: input times must be finite, "
                                f"non-empty and increasing")
            values = self.accessor(_get(sampler, "output")).astype(np.float64)
            per_key = 3 if interpolation == "CUBICSPLINE" else 1
            if len(values) % (per_key * len(keys)):
                raise self.fail(f"animations[{index}].samplers[{s}]: {len(values)} output values "
                                f"do not match {len(keys)} keys")
            width = {"translation": 3, "scale": 3, "rotation": 4}.get(path)
            if path == "weights":
                values = values.reshape(per_key * len(keys), -1)
            elif values.shape[1] != width or len(values) != per_key * len(keys):
                raise self.fail(f"animations[{index}].samplers[{s}]: output shape {values.shape} "
                                f"does not fit {path}")
            out.append((node, path, keys, values, interpolation))
        return out

    # ----------------------------------------------------------------- evaluation

    def sequence(self, fps: float, animation, node_name: str | None, space: str,
                 progress: Progress | None) -> MeshSequence:
        nodes = self.gltf.nodes or []
        parents = self.parents()
        if node_name is not None:
            matches = [i for i, n in enumerate(nodes) if n.name == node_name]
            if not matches:
                raise self.fail(f"no node named {node_name!r}")
            if _get(nodes[matches[0]], "mesh") is None:
                raise self.fail(f"node {node_name!r} has no mesh")
            order = matches[:1]
        else:
            order = self.depth_first(self.scene_roots())
        anim = self.pick_animation(animation)
        channels = self.channels(anim)
        if channels:
            start = min(k[0] for _, _, k, _, _ in channels)
            end = max(k[-1] for _, _, k, _, _ in channels)
            count = math.floor((end - start) * fps + 1e-9) + 1
            if count > self.limits.max_frames:
                raise LimitExceededError(
                    f"{self.source}: {end - start:g} s of animation at {fps:g} fps is {count:,} frames, more than "
                    f"the limit of {self.limits.max_frames:,}")
            self.reserve(8 * count, "the frame times")
            times = start + np.arange(count, dtype=np.float64) / fps
        else:
            start, times = 0.0, np.zeros(1)
        n_frames = len(times)

        self.reserve(sum(8 * n_frames * (4 if path == "rotation" else 3 if path != "weights" else values.shape[1])
                         for _, path, _, values, _ in channels), "the sampled channels")
        # Per-node local TRS, animated where a channel targets it.
        trs: dict[int, dict[str, np.ndarray]] = {}
        node_weights: dict[int, np.ndarray] = {}
        for target, path, keys, values, interpolation in channels:
            if path == "weights":
                node_weights[target] = sample(times, keys, values, interpolation)
            else:
                trs.setdefault(target, {})[path] = sample(times, keys, values, interpolation,
                                                          rotation=path == "rotation")
        world_cache: dict[int, np.ndarray] = {}

        def local(i: int) -> np.ndarray:
            n = nodes[i]
            matrix = _get(n, "matrix")
            if matrix is not None and i not in trs:
                m = np.asarray(matrix, dtype=np.float64)
                if m.shape != (16,):
                    raise self.fail(f"nodes[{i}].matrix must have 16 numbers")
                return np.broadcast_to(m.reshape(4, 4).T, (n_frames, 4, 4))
            anim_ = trs.get(i, {})
            t = anim_.get("translation", np.broadcast_to(np.asarray(_get(n, "translation", [0, 0, 0]), float),
                                                         (n_frames, 3)))
            r = anim_.get("rotation", np.broadcast_to(np.asarray(_get(n, "rotation", [0, 0, 0, 1]), float),
                                                      (n_frames, 4)))
            s = anim_.get("scale", np.broadcast_to(np.asarray(_get(n, "scale", [1, 1, 1]), float), (n_frames, 3)))
            m = np.zeros((n_frames, 4, 4))
            m[:, :3, :3] = _quat_matrix(np.asarray(r, float)) * np.asarray(s, float)[:, None, :]
            m[:, :3, 3] = t
            m[:, 3, 3] = 1
            return m

        def world(i: int) -> np.ndarray:
            """Node i's world matrix per frame: the chain up to its root, walked without recursion."""
            chain = [i]
            while chain[-1] not in world_cache and chain[-1] in parents:
                chain.append(parents[chain[-1]])
                if len(chain) > len(nodes):
                    raise self.fail("the node hierarchy has a cycle")
            m = world_cache.get(chain[-1])
            for j in reversed(chain):
                if j in world_cache:
                    continue
                self.reserve(128 * n_frames, f"the matrices of nodes[{j}]")
                m = local(j) if m is None else m @ local(j)
                world_cache[j] = m
            return world_cache[i]

        parts, faces, submeshes = [], [], []
        v_total = f_total = 0
        for i in order:
            n = nodes[i]
            mesh_index = _get(n, "mesh")
            if mesh_index is None:
                continue
            mesh = self.item("meshes", mesh_index)
            skin_index = _get(n, "skin")
            for p, prim in enumerate(_get(mesh, "primitives", [])):
                mode = _get(prim, "mode", _TRIANGLES)
                label = f"meshes[{mesh_index}].primitives[{p}]"
                if mode not in (_TRIANGLES, _TRIANGLE_STRIP, _TRIANGLE_FAN):
                    warnings.warn(f"{self.source}: {label} (node {n.name!r}) has mode {mode}, "
                                  f"not triangles; skipped", stacklevel=4)
                    continue
                attrs = _get(prim, "attributes")
                pos_index = _get(attrs, "POSITION")
                if pos_index is None:
                    warnings.warn(f"{self.source}: {label} has no POSITION; skipped", stacklevel=4)
                    continue
                base = self.floats(pos_index, 3, f"{label}.POSITION")
                nv = len(base)
                self.limits.check_sequence(n_frames, v_total + nv, self.source, f_total)
                self.reserve(24 * n_frames * nv, f"{label}'s positions")
                tri = self.triangles(prim, nv, mode, label)
                pos = self.morph(prim, mesh, i, base, node_weights, n_frames, label)
                if skin_index is not None:
                    pos = self.skin(skin_index, prim, pos, nv, world, label)
                    if space == "local":
                        inv = np.linalg.inv(world(i))
                        pos = np.einsum("tij,tvj->tvi", inv[:, :3, :3], pos) + inv[:, None, :3, 3]
                elif space == "world":
                    w = world(i)
                    pos = np.einsum("tij,tvj->tvi", w[:, :3, :3], pos) + w[:, None, :3, 3]
                parts.append(pos)
                faces.append(tri + v_total)
                submeshes.append(SubMesh(n.name or "", v_total, nv, f_total, len(tri), mesh.name or "", p))
                v_total += nv
                f_total += len(tri)
        if not parts:
            raise self.fail("no triangle primitives in the scene" if node_name is None
                            else f"node {node_name!r} has no triangle primitives")
        positions = np.concatenate(parts, axis=1)
        if progress is not None:
            progress(n_frames, n_frames)
        name = Path(self.source).stem
        seq_times = None if start == 0 else times
        return MeshSequence(positions.astype(np.float32), np.concatenate(faces), fps=fps, times=seq_times,
                            name=name, submeshes=tuple(submeshes))

    def triangles(self, prim, nv: int, mode: int, label: str) -> np.ndarray:
        index = _get(prim, "indices")
        if index is None:
            idx = np.arange(nv, dtype=np.int64)
        else:
            acc = self.accessor(index)
            if acc.shape[1] != 1 or acc.dtype != np.int64:
                raise self.fail(f"{label}: indices accessor {index} must be unsigned integer scalars")
            idx = acc[:, 0]
            if idx.size and (idx.min() < 0 or idx.max() >= nv):
                raise self.fail(f"{label}: vertex index {int(idx.max())} outside 0..{nv - 1}")
        if mode == _TRIANGLES:
            if len(idx) % 3:
                raise self.fail(f"{label}: {len(idx)} indices is not a multiple of 3")
            return idx.reshape(-1, 3)
        k = np.arange(max(len(idx) - 2, 0))
        if mode == _TRIANGLE_STRIP:
            odd = k % 2
            return np.stack([idx[k], idx[k + 1 + odd], idx[k + 2 - odd]], axis=1)
        return np.stack([idx[k + 1], idx[k + 2], np.full_like(k, idx[0] if len(idx) else 0)], axis=1)

    def morph(self, prim, mesh, node: int, base: np.ndarray, node_weights: dict, n_frames: int,
              label: str) -> np.ndarray:
        targets = _get(prim, "targets", [])
        pos = np.broadcast_to(base, (n_frames,) + base.shape)
        if not targets:
            return pos
        m = len(targets)
        self.reserve(24 * m * len(base) + 8 * n_frames * m + 24 * n_frames * len(base), f"{label}'s morph targets")
        raw_node = (self.raw.get("nodes") or [])[node]
        weights = (raw_node.get("weights") if isinstance(raw_node, dict) else None) or _get(mesh, "weights") \
            or [0.0] * m
        weights = np.broadcast_to(np.asarray(weights, dtype=np.float64), (n_frames, len(weights)))
        if node in node_weights:
            weights = node_weights[node]
        if weights.shape[1] != m:
            raise self.fail(f"{label}: {m} morph targets but {weights.shape[1]} weights")
        deltas = np.zeros((m,) + base.shape)
        for j, target in enumerate(targets):
            index = _get(target, "POSITION")
            if index is not None:
                d = self.floats(index, 3, f"{label}.targets[{j}].POSITION")
                if len(d) != len(base):
                    raise self.fail(f"{label}.targets[{j}]: {len(d)} deltas for {len(base)} vertices")
                deltas[j] = d
        return base[None] + np.einsum("tm,mvc->tvc", weights, deltas)

    def skin(self, skin_index: int, prim, pos: np.ndarray, nv: int, world, label: str) -> np.ndarray:
        skin = self.item("skins", skin_index)
        joints = list(_get(skin, "joints", []))
        if not joints:
            raise self.fail(f"skins[{skin_index}] has no joints")
        n_nodes = len(self.gltf.nodes or [])
        for k, j in enumerate(joints):
            if not isinstance(j, int) or isinstance(j, bool) or not 0 <= j < n_nodes:
                raise self.fail(f"skins[{skin_index}].joints[{k}] is node {j!r}, which does not exist "
                                f"({n_nodes} nodes defined)")
        ibm_index = _get(skin, "inverseBindMatrices")
        if ibm_index is None:
            ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4))
        else:
            raw = self.floats(ibm_index, 16, f"skins[{skin_index}].inverseBindMatrices")
            if len(raw) < len(joints):
                raise self.fail(f"skins[{skin_index}]: {len(raw)} inverse bind matrices for {len(joints)} joints")
            ibm = raw[:len(joints)].reshape(-1, 4, 4).transpose(0, 2, 1)
        self.reserve(128 * pos.shape[0] * len(joints), f"skins[{skin_index}]'s joint matrices")
        joint_mats = np.stack([world(j) for j in joints], axis=1) @ ibm[None]  # (T, J, 4, 4)
        attrs = _get(prim, "attributes")
        sets_j, sets_w = [], []
        s = 0
        while _get(attrs, f"JOINTS_{s}") is not None and _get(attrs, f"WEIGHTS_{s}") is not None:
            jj = self.accessor(_get(attrs, f"JOINTS_{s}"))
            ww = self.floats(_get(attrs, f"WEIGHTS_{s}"), 4, f"{label}.WEIGHTS_{s}")
            if jj.dtype != np.int64 or jj.shape != (nv, 4) or ww.shape != (nv, 4):
                raise self.fail(f"{label}: JOINTS_{s}/WEIGHTS_{s} must be {nv} unsigned-integer/float VEC4s")
            if jj.size and (jj.min() < 0 or jj.max() >= len(joints)):
                raise self.fail(f"{label}: JOINTS_{s} refers to joint {int(jj.max())}, skin has {len(joints)}")
            sets_j.append(jj)
            sets_w.append(ww)
            s += 1
        if not sets_j:
            raise self.fail(f"{label}: skinned node but the primitive has no JOINTS_0/WEIGHTS_0")
        jidx = np.concatenate(sets_j, axis=1)
        wts = np.concatenate(sets_w, axis=1)
        self.reserve(128 * nv * jidx.shape[1] + 24 * pos.shape[0] * nv, f"{label}'s skinning")
        out = np.empty(pos.shape)
        for t in range(pos.shape[0]):
            mats = np.einsum("vs,vsij->vij", wts, joint_mats[t][jidx])
            out[t] = np.einsum("vij,vj->vi", mats[:, :3, :3], pos[t]) + mats[:, :3, 3]
        return out


def _element_size(ctype: int, type_: str) -> int:
    size = _COMPONENT_DTYPES[ctype].itemsize
    rows, cols = _TYPE_SHAPES[type_]
    if cols == 1:
        return rows * size
    return (rows * size + 3) // 4 * 4 * cols


# --------------------------------------------------------------------------- export

_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLOAT, _UNSIGNED_SHORT, _UNSIGNED_INT = 5126, 5123, 5125
_POINTS = 0
_INTERPOLATIONS = ("STEP", "LINEAR")


@dataclass(frozen=True)
class ExportOptions:
    """How ``build``/``save`` lay a sequence out as glTF.

    interpolation: "STEP" (frame i is shown from its time until the next frame's) or
        "LINEAR" (neighbouring frames blend in between).
    keyframe_interval: 0: every frame's morph target is its offset from frame 0.
        K > 0: frames at multiples of K are key frames, stored relative to frame 0,
        and the others relative to the key frame before them; such a frame plays with
        weight 1 on its own target and on its key frame's.  Smaller deltas, for targets
        that are quantised or compressed afterwards.
    """

    interpolation: str = "STEP"
    keyframe_interval: int = 0

    def __post_init__(self) -> None:
        if self.interpolation not in _INTERPOLATIONS:
            raise InvalidOptionsError(f"interpolation must be one of {', '.join(_INTERPOLATIONS)}, "
                                      f"got {self.interpolation!r}")
        k = self.keyframe_interval
        if not isinstance(k, int) or isinstance(k, bool) or k < 0:
            raise InvalidOptionsError(f"keyframe_interval must be an integer >= 0, got {k!r}")


@dataclass(frozen=True)
class GltfExport:
    """A sequence laid out as glTF 2.0.

    document: the glTF JSON (a dict); its one buffer is ``binary`` and has no uri (the
        GLB binary chunk; ``gltf_bytes`` embeds it as a data URI instead).
    frame_accessors[t][p]: index of the accessor holding frame t of primitive p
        (primitives in sub-mesh order): POSITION for t = 0, else the POSITION of morph
        target t - 1, which is frame t minus frame ``references[t]``.
    references[t]: 0, or with a key-frame interval K the key frame before t (for a key
        frame t: 0); ``references[0]`` is 0 and unused.
    """

    document: dict
    binary: bytes
    frame_accessors: tuple[tuple[int, ...], ...]
    references: tuple[int, ...]


def build(seq: MeshSequence, options: ExportOptions | None = None,
          progress: Progress | None = None) -> GltfExport:
    """Lay ``seq`` out as glTF: per sub-mesh a primitive (consecutive sub-meshes of one
    node and mesh share a node and mesh; a sequence without sub-meshes is one
    primitive) whose POSITION is frame 0, one morph target per further frame and, for
    each node, an animation channel of its morph weights keyed at the frame times.
    A sub-mesh without faces becomes a POINTS primitive (which ``load`` skips), one
    without vertices is left out.

    Key times are float32 rounded down, so that a player sampling at a frame's own time
    shows exactly that frame; when the last time is not a float32 a closing key one
    float32 step later repeats the last frame, so that the animation's duration covers it.
    progress: ``progress(done, total)`` is called as frames are laid out.
    """
    options = options or ExportOptions()
    n_frames = seq.n_frames
    groups = _primitive_groups(seq)
    references = _references(n_frames, options.keyframe_interval)
    out = _Binary()
    meshes, nodes, prim_slices = [], [], []
    for node_name, mesh_name, subs in groups:
        primitives = []
        for sub in subs:
            part = slice(sub.vertex_start, sub.vertex_start + sub.vertex_count)
            faces = seq.faces[sub.face_start:sub.face_start + sub.face_count] - sub.vertex_start
            primitive: dict = {"attributes": {"POSITION": out.positions(seq.positions[0, part])}}
            if len(faces):
                ctype, dtype = ((_UNSIGNED_SHORT, "<u2") if sub.vertex_count <= 0xFFFF
                                else (_UNSIGNED_INT, "<u4"))
                primitive["indices"] = out.accessor(faces.astype(dtype).ravel(), ctype, "SCALAR",
                                                    _ELEMENT_ARRAY_BUFFER)
            else:
                primitive["mode"] = _POINTS
            primitives.append(primitive)
            prim_slices.append(part)
        mesh = {"primitives": primitives}
        node = {"mesh": len(meshes)}
        if mesh_name:
            mesh["name"] = mesh_name
        if node_name:
            node["name"] = node_name
        meshes.append(mesh)
        nodes.append(node)
    all_primitives = [p for mesh in meshes for p in mesh["primitives"]]
    frame_accessors = [tuple(p["attributes"]["POSITION"] for p in all_primitives)]
    if progress is not None:
        progress(1, n_frames)
    for t in range(1, n_frames):
        delta = seq.positions[t] - seq.positions[references[t]]
        row = []
        for primitive, part in zip(all_primitives, prim_slices):
            index = out.positions(delta[part])
            primitive.setdefault("targets", []).append({"POSITION": index})
            row.append(index)
        frame_accessors.append(tuple(row))
        if progress is not None:
            progress(t + 1, n_frames)
    document: dict = {"asset": {"version": "2.0", "generator": "meshseq"}, "scene": 0,
                      "scenes": [{"nodes": list(range(len(nodes)))}], "nodes": nodes, "meshes": meshes}
    if seq.name:
        document["scenes"][0]["name"] = seq.name
    if n_frames > 1:
        keys, weights = _weight_keys(seq, references)
        time_accessor = out.accessor(keys, _FLOAT, "SCALAR", None, bounds=True)
        weight_accessor = out.scalars(weights.ravel())
        document["animations"] = [{
            "name": seq.name or "frames",
            "samplers": [{"input": time_accessor, "output": weight_accessor,
                          "interpolation": options.interpolation} for _ in nodes],
            "channels": [{"sampler": i, "target": {"node": i, "path": "weights"}} for i in range(len(nodes))],
        }]
    document["accessors"], document["bufferViews"] = out.accessors, out.views
    binary = out.getvalue()
    document["buffers"] = [{"byteLength": len(binary)}]
    return GltfExport(document, binary, tuple(frame_accessors), tuple(references))


def glb_bytes(document: dict, binary: bytes) -> bytes:
    """A ``.glb`` file: the JSON chunk (space-padded) and the binary chunk (zero-padded)."""
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), _CHUNK_JSON) + text
    if binary:
        padded = binary + b"\x00" * (-len(binary) % 4)
        body += struct.pack("<II", len(padded), _CHUNK_BIN) + padded
    return _GLB_MAGIC + struct.pack("<II", 2, 12 + len(body)) + body


def gltf_bytes(document: dict, binary: bytes) -> bytes:
    """A self-contained ``.gltf`` file: buffer 0 becomes a base64 data URI."""
    document = dict(document)
    document["buffers"] = [dict(document["buffers"][0],
                                uri="data:application/octet-stream;base64," + base64.b64encode(binary).decode("ascii"))]
    return json.dumps(document, separators=(",", ":")).encode("utf-8")


def save(seq: MeshSequence, path: str | os.PathLike, *, options: ExportOptions | None = None,
         progress: Progress | None = None) -> None:
    """Write ``seq`` as ``.glb`` (or, for any other suffix, a self-contained ``.gltf``),
    laid out by ``build``; an existing file is replaced atomically."""
    target = os.fspath(path)
    exported = build(seq, options, progress)
    pack = glb_bytes if target.lower().endswith(".glb") else gltf_bytes
    write_atomically(target, pack(exported.document, exported.binary))


def _primitive_groups(seq: MeshSequence) -> list[tuple[str, str, list[SubMesh]]]:
    """(node name, mesh name, sub-meshes) per node: consecutive sub-meshes with the same
    node and mesh names and increasing primitive numbers form one mesh."""
    subs = seq.submeshes or (SubMesh(seq.name, 0, seq.n_vertices, 0, seq.n_faces),)
    v = f = 0
    for sub in subs:
        if sub.vertex_start != v or (sub.face_start != f and sub.face_count):  # an empty range may start anywhere
            raise InvalidSequenceError(f"sub-mesh {sub.name!r}: glTF export needs sub-meshes that tile the "
                                       f"vertices and faces in order (expected starts {v} and {f})")
        faces = seq.faces[f:f + sub.face_count]
        if faces.size and (faces.min() < v or faces.max() >= v + sub.vertex_count):
            raise InvalidSequenceError(f"sub-mesh {sub.name!r}: a face uses a vertex of another sub-mesh")
        v += sub.vertex_count
        f += sub.face_count
    if v != seq.n_vertices or f != seq.n_faces:
        raise InvalidSequenceError(f"the sub-meshes cover {v} of {seq.n_vertices} vertices and {f} of "
                                   f"{seq.n_faces} faces; glTF export needs all of them")
    groups: list[tuple[str, str, list[SubMesh]]] = []
    for sub in subs:
        if sub.vertex_count == 0:
            continue  # nothing to draw (and glTF accessors hold at least one element)
        last = groups[-1] if groups else None
        if last and (last[0], last[1]) == (sub.name, sub.mesh_name) and last[2][-1].primitive < sub.primitive:
            last[2].append(sub)
        else:
            groups.append((sub.name, sub.mesh_name, [sub]))
    return groups


def _references(n_frames: int, keyframe_interval: int) -> list[int]:
    if keyframe_interval == 0:
        return [0] * n_frames
    return [0 if t % keyframe_interval == 0 else t - t % keyframe_interval for t in range(n_frames)]


def _weight_keys(seq: MeshSequence, references: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Float32 key times (``key_times``) and the (keys, T - 1) weights that select each
    frame."""
    times = seq.frame_times()
    if times[0] < 0:
        raise InvalidSequenceError(f"glTF animation times start at 0 or later, the sequence starts at {times[0]:g} s")
    keys = key_times(times)
    n = seq.n_frames
    weights = np.zeros((len(keys), n - 1), dtype=np.float32)
    for t in range(1, n):
        weights[t, t - 1] = 1
        if references[t]:
            weights[t, references[t] - 1] = 1
    weights[n:] = weights[n - 1]
    return keys, weights


def key_times(times: np.ndarray) -> np.ndarray:
    """glTF (float32) key times for frames at ``times``: each rounded down, so that a
    player sampling at a frame's own time shows that frame, and when the last one was
    rounded, a closing key at the float32 just above the last time (to repeat the last
    frame), so that the animation's duration covers it."""
    times = np.asarray(times, dtype=np.float64)
    keys = times.astype(np.float32)
    above = keys.astype(np.float64) > times
    keys[above] = np.nextafter(keys[above], np.float32(-np.inf))
    if keys[-1] < times[-1]:  # the float32 just above the last time
        keys = np.append(keys, np.nextafter(keys[-1], np.float32(np.inf)))
    if np.any(np.diff(keys) <= 0):
        raise InvalidSequenceError("two frame times fall on the same float32 value; glTF key times are float32")
    return keys


class _Binary:
    """The one binary buffer of an export: a 4-byte-aligned buffer view per accessor."""

    def __init__(self) -> None:
        self._chunks: list[bytes] = []
        self._length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def accessor(self, array: np.ndarray, ctype: int, type_: str, target: int | None,
                 bounds: bool = False) -> int:
        """Store ``array`` (already of the component type, (count,) or (count, k)) as an accessor."""
        accessor = {"bufferView": self.view(np.ascontiguousarray(array).tobytes(), target),
                    "componentType": ctype, "count": len(array), "type": type_}
        if bounds:
            flat = array.reshape(len(array), -1)
            accessor["min"] = [float(x) for x in flat.min(axis=0)]
            accessor["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def scalars(self, values: np.ndarray) -> int:
        """float32 scalars, as a sparse accessor over zeros when that is smaller: the
        one-hot morph weights of T frames are T * (T - 1) floats of which about T are
        non-zero, so storing them densely would grow with the square of the frame count."""
        values = np.asarray(values, dtype="<f4")
        nonzero = np.flatnonzero(values)
        if 8 * len(nonzero) >= 4 * len(values):
            return self.accessor(values, _FLOAT, "SCALAR", None)
        self.accessors.append({"componentType": _FLOAT, "count": len(values), "type": "SCALAR", "sparse": {
            "count": len(nonzero),
            "indices": {"bufferView": self.view(nonzero.astype("<u4").tobytes(), None),
                        "componentType": _UNSIGNED_INT},
            "values": {"bufferView": self.view(values[nonzero].tobytes(), None)}}})
        return len(self.accessors) - 1

    def view(self, data: bytes, target: int | None) -> int:
        """A 4-byte-aligned buffer view of ``data``; its index."""
        view = {"buffer": 0, "byteOffset": self._length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self._chunks += [data, b"\x00" * (-len(data) % 4)]
        self._length += len(data) + (-len(data) % 4)
        self.views.append(view)
        return len(self.views) - 1

    def positions(self, points: np.ndarray) -> int:
        """(n, 3) float32 positions or deltas, with the exact min/max glTF requires."""
        return self.accessor(np.asarray(points, dtype="<f4"), _FLOAT, "VEC3", _ARRAY_BUFFER, bounds=True)

    def getvalue(self) -> bytes:
        return b"".join(self._chunks)


def _sniff(file: BinaryIO) -> bool:
    return file.read(4) == _GLB_MAGIC


register(FormatSpec("gltf", (".glb", ".gltf"), load=load, save=save, sniff=_sniff,
                    load_options=("animation", "node", "space", "resource_root", "limits"), save_options=("options",)))
