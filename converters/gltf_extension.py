"""The ``MSQ_mesh_sequence_compression`` glTF extension (prototype; see
``spec/extensions/MSQ_mesh_sequence_compression/README.md``).

A ``.glb`` whose animated geometry travels as one ``.msq`` stream in a bufferView.  The
document is the plain morph-target export of ``gltf.build`` of the *decoded*
sequence: per sub-mesh a primitive whose POSITION is frame 0 and whose morph target j
is frame j + 1 minus frame 0, with a ``weights`` animation that selects the frames.
Those POSITION, target and index accessors have no bufferView (unless an uncompressed
fallback is kept); each primitive's extension object names the stream's bufferView and
its sub-mesh, and a decoder fills the accessors from the decoded stream.  Because the
document describes the decoded values, its min/max are exact.

``encode`` writes such a file, ``decode`` restores the plain morph-target ``.glb`` from
one, ``sequence`` decodes just the stream.  In the registry it is the format
``msq.glb``: a ``.glb`` that lists the extension in ``extensionsUsed`` (whatever its
name), or any file named ``.msq.glb``.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

from meshseq_format import codec
from meshseq_format.bytesio import write_atomically
from meshseq_format.errors import InputFormatError, StreamError
from meshseq_format.model import MeshSequence, Progress, SubMesh
from meshseq_format.options import EncodeOptions

from . import gltf
from .registry import FormatSpec, register

EXTENSION = "MSQ_mesh_sequence_compression"

_FLOAT, _ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 5126, 34962, 34963
_INDEX_DTYPES = {5121: np.dtype("<u1"), 5123: np.dtype("<u2"), 5125: np.dtype("<u4")}


def encode(seq: MeshSequence, options: EncodeOptions | None = None, *, fallback: bool = False,
           interpolation: str = "STEP", progress: Progress | None = None) -> bytes:
    """``seq`` as a ``.glb`` carrying its ``.msq`` stream under the extension.

    fallback: also keep the uncompressed accessors, so that loaders without the
        extension show the same frames (the extension is then used, not required).
    interpolation: of the ``weights`` animation, "STEP" or "LINEAR" (``gltf``).
    """
    stream = codec.encode(seq, options, progress)
    decoded = codec.decode(stream)
    exported = gltf.build(decoded, gltf.ExportOptions(interpolation=interpolation))
    # build() makes a primitive of each sub-mesh that has vertices, in order
    drawn = [k for k, sub in enumerate(decoded.submeshes or (None,)) if sub is None or sub.vertex_count]
    document = copy.deepcopy(exported.document)
    accessors = document["accessors"]
    primitives = [p for mesh in document["meshes"] for p in mesh["primitives"]]
    compressed = sorted({index for p in primitives for index in _geometry_accessors(p)})
    dropped = set()
    if not fallback:
        for index in compressed:
            dropped.add(accessors[index].pop("bufferView"))
            accessors[index].pop("byteOffset", None)
    binary, (stream_view,) = _repack(document, exported.binary, dropped, [(stream, None)])
    for k, primitive in zip(drawn, primitives, strict=True):
        primitive.setdefault("extensions", {})[EXTENSION] = {"bufferView": stream_view, "submesh": k}
    document["extensionsUsed"] = [EXTENSION]
    if not fallback:
        document["extensionsRequired"] = [EXTENSION]
    return gltf.glb_bytes(document, binary)


def decode(data: bytes, source: str = "glTF") -> tuple[dict, bytes]:
    """The plain morph-target glTF (document, binary) of an extension ``.glb``: every
    accessor the extension covers filled from the decoded stream, the stream (and any
    fallback data it replaces) removed, the extension gone from the document."""
    document, binary = gltf.parse_container(data, source)
    with _malformed(source):
        return _restore(document, binary, source)


def stream(data: bytes, source: str = "glTF") -> bytes:
    """The ``.msq`` stream an extension ``.glb`` carries (exactly one)."""
    with _malformed(source):
        return _stream_bytes(*_the_stream(data, source))


def sequence(data: bytes, source: str = "glTF") -> MeshSequence:
    """The mesh sequence of an extension ``.glb``'s one stream."""
    with _malformed(source):
        return _decode_stream(*_the_stream(data, source))


def uses_extension(data: bytes) -> bool:
    """Whether glTF/GLB bytes list the extension in ``extensionsUsed``."""
    try:
        document, _ = gltf.parse_container(data, "glTF")
    except InputFormatError:
        return False
    return _lists_extension(document)


def _lists_extension(document) -> bool:
    used = document.get("extensionsUsed") if isinstance(document, dict) else None
    return isinstance(used, list) and EXTENSION in used


# ---------------------------------------------------------------- helpers

@contextlib.contextmanager
def _malformed(source: str) -> Iterator[None]:
    """A JSON value of the wrong type or shape somewhere is an ``InputFormatError``."""
    try:
        yield
    except (KeyError, TypeError, AttributeError, IndexError, ValueError) as err:
        raise InputFormatError(f"{source}: malformed glTF ({type(err).__name__}: {err})") from err


def _restore(document: dict, binary: bytes | None, source: str) -> tuple[dict, bytes]:
    users = _extension_primitives(document, source)
    if binary is None or len(document.get("buffers") or []) != 1 or "uri" in document["buffers"][0]:
        raise InputFormatError(f"{source}: {EXTENSION} is read from a .glb with one buffer, its binary chunk")
    accessors = document.get("accessors") or []
    streams: dict[int, MeshSequence] = {}
    filled: dict[int, np.ndarray] = {}
    for label, primitive, ext in users:
        view, k = ext.get("bufferView"), ext.get("submesh")
        if not _is_index(view) or not _is_index(k):
            raise InputFormatError(f"{source}: {label}.extensions.{EXTENSION} needs integer bufferView and submesh")
        if view not in streams:
            streams[view] = _decode_stream(document, binary, view, source)
        seq = streams[view]
        subs = seq.submeshes or (SubMesh("", 0, seq.n_vertices, 0, seq.n_faces),)
        if k >= len(subs):
            raise InputFormatError(f"{source}: {label}: submesh {k}, the stream has {len(subs)}")
        for index, values in _fills(seq, subs[k], primitive, label, source).items():
            filled[index] = _as_accessor(accessors, index, values, label, source)
        del primitive["extensions"][EXTENSION]
        if not primitive["extensions"]:
            del primitive["extensions"]
    still_used = {a.get("bufferView") for i, a in enumerate(accessors) if i not in filled}
    if set(streams) & still_used:
        raise InputFormatError(f"{source}: an accessor reads the {EXTENSION} stream's bufferView")
    _check_views(document, binary, source)
    replaced = {accessors[i].pop("bufferView", None) for i in filled} - still_used - {None}
    for i in filled:
        accessors[i].pop("byteOffset", None)
    order = sorted(filled)
    indices = _index_accessors(document)
    new_data = [(filled[i].tobytes(), _ELEMENT_ARRAY_BUFFER if i in indices else _ARRAY_BUFFER) for i in order]
    binary, views = _repack(document, binary, set(streams) | replaced, new_data)
    for index, view in zip(order, views):
        accessors[index]["bufferView"] = view
    for key in ("extensionsUsed", "extensionsRequired"):
        names = [name for name in document.get(key, []) if name != EXTENSION]
        if names:
            document[key] = names
        else:
            document.pop(key, None)
    return document, binary


def _is_index(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _geometry_accessors(primitive: dict) -> list[int]:
    """The accessors the extension covers: POSITION, each target's POSITION, indices."""
    out = [primitive["attributes"]["POSITION"]] + [t["POSITION"] for t in primitive.get("targets", [])]
    return out + ([primitive["indices"]] if "indices" in primitive else [])


def _index_accessors(document: dict) -> set[int]:
    return {p["indices"] for mesh in document.get("meshes") or [] for p in mesh.get("primitives") or []
            if "indices" in p}


def _extension_primitives(document: dict, source: str) -> list[tuple[str, dict, dict]]:
    """(label, primitive, extension object) of every primitive using the extension."""
    users = []
    for m, mesh in enumerate(document.get("meshes") or []):
        for p, primitive in enumerate(mesh.get("primitives") or []):
            ext = (primitive.get("extensions") or {}).get(EXTENSION)
            if ext is not None:
                if not isinstance(ext, dict):
                    raise InputFormatError(f"{source}: meshes[{m}].primitives[{p}]: {EXTENSION} must be an object")
                users.append((f"meshes[{m}].primitives[{p}]", primitive, ext))
    if not users:
        raise InputFormatError(f"{source}: no primitive uses {EXTENSION}")
    return users


def _the_stream(data: bytes, source: str) -> tuple[dict, bytes, int, str]:
    """(document, binary, the stream's bufferView, source) of a glb with exactly one stream."""
    document, binary = gltf.parse_container(data, source)
    views = {ext.get("bufferView") for _, _, ext in _extension_primitives(document, source)}
    if len(views) != 1:
        raise InputFormatError(f"{source}: {len(views)} {EXTENSION} streams; one sequence needs exactly one")
    if binary is None:
        raise InputFormatError(f"{source}: {EXTENSION} is read from a .glb's binary chunk")
    return document, binary, views.pop(), source


def _decode_stream(document: dict, binary: bytes, view: int, source: str) -> MeshSequence:
    data = _stream_bytes(document, binary, view, source)
    try:
        return codec.decode(data)
    except StreamError as exc:
        raise type(exc)(f"{source}: bufferViews[{view}]: {exc}") from exc


def _stream_bytes(document: dict, binary: bytes, view: int, source: str) -> bytes:
    views = document.get("bufferViews") or []
    if not _is_index(view) or view >= len(views):
        raise InputFormatError(f"{source}: {EXTENSION} names bufferViews[{view}], which does not exist")
    bv = views[view]
    start, length = bv.get("byteOffset", 0), bv.get("byteLength")
    if bv.get("buffer") != 0 or not _is_index(start) or not _is_index(length) or start + length > len(binary):
        raise InputFormatError(f"{source}: bufferViews[{view}] (the {EXTENSION} stream) lies outside the "
                               f"binary chunk ({len(binary)} bytes)")
    return bytes(binary[start:start + length])


def _fills(seq: MeshSequence, sub: SubMesh, primitive: dict, label: str, source: str) -> dict[int, np.ndarray]:
    """Accessor index -> the values the extension defines for it."""
    part = slice(sub.vertex_start, sub.vertex_start + sub.vertex_count)
    targets = primitive.get("targets") or []
    if len(targets) != seq.n_frames - 1:
        raise InputFormatError(f"{source}: {label} has {len(targets)} morph targets, the stream "
                               f"{seq.n_frames} frames (needs frames - 1)")
    frame0 = seq.positions[0, part]
    out = {primitive["attributes"]["POSITION"]: frame0}
    for j, target in enumerate(targets):
        out[target["POSITION"]] = seq.positions[j + 1, part] - frame0
    if "indices" in primitive:
        out[primitive["indices"]] = (seq.faces[sub.face_start:sub.face_start + sub.face_count]
                                     - sub.vertex_start).ravel()
    elif sub.face_count:
        raise InputFormatError(f"{source}: {label} needs an indices accessor for its {sub.face_count} triangles")
    return out


def _as_accessor(accessors: list, index: int, values: np.ndarray, label: str, source: str) -> np.ndarray:
    """``values`` in the accessor's component type, after checking that the accessor
    exists and has their shape (float VEC3 positions or unsigned SCALAR indices)."""
    if not _is_index(index) or index >= len(accessors):
        raise InputFormatError(f"{source}: {label} names accessors[{index}], which does not exist")
    acc = accessors[index]
    if values.ndim == 2:
        ok = acc.get("componentType") == _FLOAT and acc.get("type") == "VEC3" and acc.get("count") == len(values)
        expected = f"{len(values)} float VEC3"
    else:
        dtype = _INDEX_DTYPES.get(acc.get("componentType"))
        ok = (dtype is not None and acc.get("type") == "SCALAR" and acc.get("count") == len(values)
              and (not values.size or values.max() <= np.iinfo(dtype).max))
        expected = f"{len(values)} unsigned SCALAR indices"
    if not ok:
        raise InputFormatError(f"{source}: accessors[{index}] ({label}) must be {expected} to hold the stream's data")
    return values.astype("<f4" if values.ndim == 2 else dtype)


def _check_views(document: dict, binary: bytes, source: str) -> None:
    for i, view in enumerate(document.get("bufferViews") or []):
        start, length = view.get("byteOffset", 0), view.get("byteLength")
        if view.get("buffer") != 0 or not _is_index(start) or not _is_index(length) or start + length > len(binary):
            raise InputFormatError(f"{source}: bufferViews[{i}] lies outside the binary chunk ({len(binary)} bytes)")


def _repack(document: dict, binary: bytes, dropped: set[int],
            appended: list[tuple[bytes, int | None]]) -> tuple[bytes, list[int]]:
    """Rebuild buffer 0 without the ``dropped`` bufferViews and with ``appended`` (data,
    target) views at its end, each 4-byte aligned; renumbers every bufferView reference
    in ``document`` and returns the new binary and the appended views' indices."""
    views = document.get("bufferViews") or []
    chunks: list[bytes] = []
    new_views: list[dict] = []
    remap: dict[int, int] = {}

    def add(data: bytes, fields: dict) -> int:
        offset = sum(len(c) for c in chunks)
        new_views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(data), **fields})
        chunks.append(data + b"\0" * (-len(data) % 4))
        return len(new_views) - 1

    for i, view in enumerate(views):
        if i in dropped:
            continue
        start = view.get("byteOffset", 0)
        fields = {k: v for k, v in view.items() if k not in ("buffer", "byteOffset", "byteLength")}
        remap[i] = add(binary[start:start + view["byteLength"]], fields)
    added = [add(data, {} if target is None else {"target": target}) for data, target in appended]
    for accessor in document.get("accessors") or []:
        if "bufferView" in accessor:
            accessor["bufferView"] = remap[accessor["bufferView"]]
        for part in ("indices", "values"):
            block = (accessor.get("sparse") or {}).get(part)
            if block is not None:
                block["bufferView"] = remap[block["bufferView"]]
    for image in document.get("images") or []:
        if "bufferView" in image:
            image["bufferView"] = remap[image["bufferView"]]
    document["bufferViews"] = new_views
    out = b"".join(chunks)
    document["buffers"] = [{"byteLength": len(out)}]
    return out, added


# ---------------------------------------------------------------- registry

def _load(path: str, *, fps: float | None = None, progress: Progress | None = None) -> MeshSequence:
    seq = sequence(Path(path).read_bytes(), path)
    return dataclasses.replace(seq, fps=fps) if fps is not None else seq


def _save(seq: MeshSequence, path: str, *, options: EncodeOptions | None = None, fallback: bool = False,
          interpolation: str = "STEP", progress: Progress | None = None) -> None:
    write_atomically(path, encode(seq, options, fallback=fallback, interpolation=interpolation, progress=progress))


def _sniff(file: BinaryIO) -> bool:
    """A GLB whose JSON chunk lists the extension in ``extensionsUsed``."""
    header = file.read(20)
    if len(header) < 20 or header[:4] != b"glTF":  # GLB header, then the JSON chunk's header
        return False
    length, kind = struct.unpack_from("<II", header, 12)
    if kind != 0x4E4F534A:
        return False
    try:
        return _lists_extension(json.loads(file.read(length).decode("utf-8").rstrip(" \x00")))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return False


register(FormatSpec("msq.glb", (".msq.glb",), load=_load, save=_save, sniff=_sniff,
                    save_options=("options", "fallback", "interpolation")))
