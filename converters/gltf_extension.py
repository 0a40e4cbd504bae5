"""The ``MSQ_mesh_sequence_compression`` glTF extension, revision 2 (spec:
``spec/extensions/MSQ_mesh_sequence_compression/README.md``).

A ``.glb`` that is the whole source asset (materials, textures, UVs, scenes, node
animations, ...) with the deformation of its meshes baked to positions and carried as
one ``.msq`` stream: every animation is a range of the stream's frames.  The covered
primitives' POSITION, NORMAL and indices accessors have no bufferView; their morph
targets (one per frame) and the ``weights`` tracks that select the frames are not in
the document at all: a decoder creates them.

``encode_asset`` writes such a file from a glTF asset, ``encode`` from a bare sequence;
``decode`` restores the plain glTF (everything created written out), ``sequence`` and
``stream`` give the stream's frames and bytes.  In the registry it is the format
``msq.glb``: a ``.glb`` that lists the extension in ``extensionsUsed`` (whatever its
name), or any file named ``.msq.glb``.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import math
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from meshseq_format import decoder, encoder
from meshseq_format.bytesio import read_file, write_atomically
from meshseq_format.errors import (InputFormatError, InvalidOptionsError, InvalidSequenceError, LimitExceededError,
                                   StreamError)
from meshseq_format.limits import DEFAULT_LIMITS, Limits
from meshseq_format.model import MeshSequence, Progress, SubMesh
from meshseq_format.options import EncodeOptions

from . import gltf
from .registry import FormatSpec, register

EXTENSION = "MSQ_mesh_sequence_compression"
INTERPOLATIONS = ("LINEAR", "STEP")

_FLOAT, _UNSIGNED_SHORT, _UNSIGNED_INT = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_TRIANGLES, _POINTS = 4, 0
_INDEX_DTYPES = {5121: np.dtype("<u1"), 5123: np.dtype("<u2"), 5125: np.dtype("<u4")}
_TRIANGLE_MODES = (4, 5, 6)
# Extensions whose objects point into accessors or bufferViews that this module would
# renumber without knowing it.
_UNREPACKABLE = ("KHR_draco_mesh_compression", "EXT_meshopt_compression", "KHR_meshopt_compression")
_NORMAL_CHUNK = 1 << 18  # corner-frames per block of the normal computation (about 60 bytes each at the peak)


@dataclass(frozen=True)
class Range:
    """One animation's consecutive frames of a stream (the spec's range object).

    animation: the document's animation it plays in, or None for one of its own, ``name``.
    start: the animation time of its first frame.
    """

    frames: int
    animation: int | None = None
    name: str | None = None
    start: float = 0.0

    def json(self) -> dict:
        out: dict = {"frames": self.frames}
        if self.animation is not None:
            out["animation"] = self.animation
        elif self.name:
            out["name"] = self.name
        if self.start:
            out["start"] = self.start
        return out


# ---------------------------------------------------------------- writing

def encode_asset(path: str | os.PathLike, options: EncodeOptions | None = None, *, fps: float | None = None,
                 fallback: bool = False, interpolation: str = "LINEAR", progress: Progress | None = None,
                 limits: Limits | None = None, resource_root: str | os.PathLike | None = None) -> bytes:
    """The glTF asset at ``path`` as an extension ``.glb``: everything of it kept, the
    deformation (skinning, animated morph weights) of every animation, sampled at
    ``fps`` (default 30) in the mesh nodes' own space, carried by one stream.

    fallback: also write the plain morph targets and weights channels, for loaders
        without the extension (the extension is then used, not required).
    interpolation: of the weights tracks that select the frames, "LINEAR" or "STEP".
    limits, resource_root: the resource policy and the folder external buffers may come
        from, as in ``meshseq_converters.gltf.load`` (default: the asset's own folder).
    """
    return encode_asset_and_sequence(path, options, fps=fps, fallback=fallback, interpolation=interpolation,
                                     progress=progress, limits=limits, resource_root=resource_root)[0]


def encode_asset_and_sequence(path: str | os.PathLike, options: EncodeOptions | None = None, *,
                              fps: float | None = None, fallback: bool = False, interpolation: str = "LINEAR",
                              progress: Progress | None = None, limits: Limits | None = None,
                              resource_root: str | os.PathLike | None = None) -> tuple[bytes, MeshSequence]:
    """``encode_asset``'s file and the sequence its stream encodes (every animation's
    sampled frames, one after the other, before quantisation): what the decoded stream
    is measured against."""
    _check_interpolation(interpolation)
    source = os.fspath(path)
    asset = gltf.read_asset(source, fps=fps, space="local", limits=limits, resource_root=resource_root)
    document, buffers, samples = asset.document, asset.buffers, asset.animations
    with _malformed(source):
        _check_repackable(document, source)
        animations = document.get("animations") or []
        if not animations:
            raise InputFormatError(f"{source}: no animations: nothing deforms, nothing for {EXTENSION} to carry")
        instances = _scene_instances(document, samples[0].submeshes, source)
        covered = _deformed(document, instances, source)
        if not covered:
            raise InputFormatError(f"{source}: its animations deform no mesh (no skin, no animated morph "
                                   f"weights): nothing for {EXTENSION} to carry; they move nodes only")
        parts = [_part(seq, covered) for seq in samples]
        seq = _concatenate(parts, Path(source).stem, source)
        ranges = [Range(part.n_frames, i, animations[i].get("name"), float(part.frame_times()[0]))
                  for i, part in enumerate(parts)]
    placement = [(i, instances[k][0], instances[k][2]) for i, k in enumerate(covered)]
    return _write(document, buffers, seq, placement, ranges, options, fallback, interpolation, progress), seq


def encode(seq: MeshSequence, options: EncodeOptions | None = None, *, fallback: bool = False,
           interpolation: str = "LINEAR", progress: Progress | None = None) -> bytes:
    """A bare sequence (no source asset) as an extension ``.glb``: a node and mesh per
    run of sub-meshes (as ``gltf.build`` lays them out) and one animation, a range of
    every frame named after the sequence."""
    _check_interpolation(interpolation)
    built = gltf.build(MeshSequence(seq.positions[:1], seq.faces, name=seq.name, submeshes=seq.submeshes))
    document = copy.deepcopy(built.document)
    drawn = [k for k, sub in enumerate(seq.submeshes or (None,)) if sub is None or sub.vertex_count]
    slots = [(n, p) for n, node in enumerate(document["nodes"])
             for p in range(len(document["meshes"][node["mesh"]]["primitives"]))]
    placement = [(k, n, p) for k, (n, p) in zip(drawn, slots, strict=True)]
    ranges = [Range(seq.n_frames, None, seq.name or "frames", float(seq.frame_times()[0]))]
    return _write(document, [built.binary], seq, placement, ranges, options, fallback, interpolation, progress)


def _write(document: dict, buffers: list[bytes], seq: MeshSequence, placement: list[tuple[int, int, int]],
           ranges: list[Range], options: EncodeOptions | None, fallback: bool, interpolation: str,
           progress: Progress | None) -> bytes:
    """Encode ``seq`` (its sub-mesh k drawn by primitive p of node n for each (k, n, p) of
    ``placement``) and lay the document out around its stream."""
    stream_bytes = encoder.encode(seq, options, progress)
    decoded = decoder.decode(stream_bytes)
    document = copy.deepcopy(document)
    _cover(document, decoded, placement, ranges, interpolation)
    packer = _Packer(document, buffers)
    packer.pending(_Block(stream_bytes, [_root(document)["sequences"][0]]))
    document, binary = packer.finish()
    if fallback:
        document, binary = _Restorer(document, binary, "the encoder", keep_stream=True).restore()
    return gltf.glb_bytes(document, binary)


def _check_interpolation(interpolation: str) -> None:
    if interpolation not in INTERPOLATIONS:
        raise InvalidOptionsError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {interpolation!r}")


def _check_repackable(document: dict, source: str) -> None:
    used = [name for name in document.get("extensionsUsed") or [] if name in _UNREPACKABLE + (EXTENSION,)]
    if used:
        raise InputFormatError(f"{source}: uses {', '.join(used)}; decompress it first "
                               f"(its data would not survive the repacking)")


def _scene_instances(document: dict, submeshes: tuple[SubMesh, ...], source: str) -> list[tuple[int, int, int]]:
    """(node, mesh, primitive) of each sub-mesh of ``gltf.load``'s sequence of the
    document: its triangle primitives in depth-first scene order, checked against the
    sub-meshes' names and primitive numbers."""
    nodes = document.get("nodes") or []
    scenes = document.get("scenes") or []
    roots = scenes[document.get("scene", 0)].get("nodes", []) if scenes else []
    out = []
    stack = list(reversed(roots))
    while stack:
        n = stack.pop()
        node = nodes[n]
        stack.extend(reversed(node.get("children", [])))
        if "mesh" not in node:
            continue
        for p, primitive in enumerate(document["meshes"][node["mesh"]]["primitives"]):
            if primitive.get("mode", _TRIANGLES) in _TRIANGLE_MODES and "POSITION" in primitive["attributes"]:
                out.append((n, node["mesh"], p))
    described = [(sub.name, sub.mesh_name, sub.primitive) for sub in submeshes]
    walked = [(nodes[n].get("name", ""), document["meshes"][m].get("name", ""), p) for n, m, p in out]
    if described != walked:
        raise InputFormatError(f"{source}: the scene's primitives do not match the sampled sequence's parts")
    return out


def _deformed(document: dict, instances: list[tuple[int, int, int]], source: str) -> list[int]:
    """The sub-meshes whose node is skinned or has morph weights some animation moves."""
    nodes, meshes = document["nodes"], document["meshes"]
    animated = {channel["target"].get("node") for animation in document.get("animations") or []
                for channel in animation["channels"] if channel["target"].get("path") == "weights"}
    covered = [k for k, (n, m, _) in enumerate(instances)
               if "skin" in nodes[n] or (n in animated and any("targets" in p for p in meshes[m]["primitives"]))]
    for n in {instances[k][0] for k in covered}:
        drawn = sum(1 for k in covered if instances[k][0] == n)
        if drawn != len(meshes[nodes[n]["mesh"]]["primitives"]):
            raise InputFormatError(f"{source}: nodes[{n}] deforms a mesh with primitives other than triangles; "
                                   f"{EXTENSION} covers whole meshes")
    return covered


def _part(seq: MeshSequence, chosen: list[int]) -> MeshSequence:
    """The sub-meshes ``chosen`` of ``seq``, re-based into a sequence of their own."""
    subs, columns, faces, v, f = [], [], [], 0, 0
    for k in chosen:
        sub = seq.submeshes[k]
        columns.append(np.arange(sub.vertex_start, sub.vertex_start + sub.vertex_count))
        faces.append(seq.faces[sub.face_start:sub.face_start + sub.face_count] - sub.vertex_start + v)
        subs.append(SubMesh(sub.name, v, sub.vertex_count, f, sub.face_count, sub.mesh_name, sub.primitive))
        v += sub.vertex_count
        f += sub.face_count
    return MeshSequence(seq.positions[:, np.concatenate(columns)], np.concatenate(faces), seq.fps, seq.times,
                        seq.name, tuple(subs))


def _concatenate(parts: list[MeshSequence], name: str, source: str) -> MeshSequence:
    """The animations' frames one after the other, in one sequence at their common rate."""
    first = parts[0]
    for part in parts[1:]:
        if not np.array_equal(part.faces, first.faces) or part.submeshes != first.submeshes:
            raise InputFormatError(f"{source}: the animations sample different triangles")
    return MeshSequence(np.concatenate([p.positions for p in parts]), first.faces, first.fps, None, name,
                        first.submeshes)


def _whole(seq: MeshSequence) -> tuple[SubMesh, ...]:
    return (SubMesh(seq.name, 0, seq.n_vertices, 0, seq.n_faces),)


def _cover(document: dict, decoded: MeshSequence, placement: list[tuple[int, int, int]], ranges: list[Range],
           interpolation: str) -> None:
    """Rewrite ``document`` so that, for each (k, n, p) of ``placement``, sub-mesh k of
    the decoded stream is drawn by primitive p of node n under the extension: what the
    stream replaces removed, the extension objects written (the stream's bufferView to
    come)."""
    nodes, meshes = document["nodes"], document["meshes"]
    subs = decoded.submeshes or _whole(decoded)
    covered_nodes = list(dict.fromkeys(n for _, n, _ in placement))
    users: dict[int, list[int]] = {}
    for n, node in enumerate(nodes):
        if "mesh" in node:
            users.setdefault(node["mesh"], []).append(n)
    for n in covered_nodes:
        m = nodes[n]["mesh"]
        if users[m][0] != n or any(u not in covered_nodes for u in users[m]):
            nodes[n]["mesh"] = len(meshes)  # a mesh of its own: instances deform differently
            meshes.append(copy.deepcopy(meshes[m]))
        mesh = meshes[nodes[n]["mesh"]]
        mesh.pop("weights", None)
        if isinstance(mesh.get("extras"), dict):
            mesh["extras"].pop("targetNames", None)
        nodes[n].pop("skin", None)
        nodes[n].pop("weights", None)
    accessors = document.setdefault("accessors", [])
    for k, n, p in placement:
        sub = subs[k]
        primitive = meshes[nodes[n]["mesh"]]["primitives"][p]
        attributes = primitive["attributes"]
        for key in [key for key in attributes if key == "TANGENT" or key.startswith(("JOINTS_", "WEIGHTS_"))]:
            del attributes[key]
        frame0 = decoded.positions[0, sub.vertex_start:sub.vertex_start + sub.vertex_count]
        attributes["POSITION"] = _new_accessor(accessors, _FLOAT, sub.vertex_count, "VEC3",
                                               min=frame0.min(axis=0).tolist(), max=frame0.max(axis=0).tolist())
        if "NORMAL" in attributes:
            attributes["NORMAL"] = _new_accessor(accessors, _FLOAT, sub.vertex_count, "VEC3")
        primitive.pop("targets", None)
        primitive.pop("mode", None)
        if sub.face_count:
            ctype = _UNSIGNED_SHORT if sub.vertex_count <= 0xFFFF else _UNSIGNED_INT
            primitive["indices"] = _new_accessor(accessors, ctype, 3 * sub.face_count, "SCALAR")
        else:
            primitive.pop("indices", None)
            primitive["mode"] = _POINTS
        primitive.setdefault("extensions", {})[EXTENSION] = {"sequence": 0, "submesh": k}
    freed = _drop_unused_skins(document)
    dead = _dead_joints(document, freed)
    renumbered = _drop_channels(document, set(covered_nodes), dead)
    _drop_nodes(document, dead)
    ranges = [Range(r.frames, renumbered.get(r.animation), r.name, r.start) for r in ranges]
    sequence = {"bufferView": None, "interpolation": interpolation, "ranges": [r.json() for r in ranges]}
    document.setdefault("extensions", {})[EXTENSION] = {"sequences": [sequence]}
    used = document.setdefault("extensionsUsed", [])
    if EXTENSION not in used:
        used.append(EXTENSION)
    document.setdefault("extensionsRequired", []).append(EXTENSION)


def _new_accessor(accessors: list, ctype: int, count: int, type_: str, **bounds) -> int:
    accessors.append({"componentType": ctype, "count": count, "type": type_, **bounds})
    return len(accessors) - 1


def _drop_channels(document: dict, covered_nodes: set[int], dead: set[int]) -> dict[int, int]:
    """Remove the ``weights`` channels of ``covered_nodes``, every channel of the
    ``dead`` nodes and the samplers only they used, then the animations left without
    channels; old -> new animation index."""
    kept, renumbered = [], {}
    for a, animation in enumerate(document.get("animations") or []):
        channels = [c for c in animation["channels"] if c["target"].get("node") not in dead and not (
            c["target"].get("path") == "weights" and c["target"].get("node") in covered_nodes)]
        if not channels:
            continue
        samplers = sorted({c["sampler"] for c in channels})
        index = {old: new for new, old in enumerate(samplers)}
        for channel in channels:
            channel["sampler"] = index[channel["sampler"]]
        animation["channels"] = channels
        animation["samplers"] = [animation["samplers"][s] for s in samplers]
        renumbered[a] = len(kept)
        kept.append(animation)
    if kept:
        document["animations"] = kept
    else:
        document.pop("animations", None)
    return renumbered


def _drop_unused_skins(document: dict) -> set[int]:
    """Remove the skins no node uses; the joints that only they had."""
    skins = document.get("skins") or []
    used = sorted({node["skin"] for node in document["nodes"] if "skin" in node})
    index = {old: new for new, old in enumerate(used)}
    for node in document["nodes"]:
        if "skin" in node:
            node["skin"] = index[node["skin"]]
    if used:
        document["skins"] = [skins[s] for s in used]
    else:
        document.pop("skins", None)
    kept = ({j for s in used for j in skins[s]["joints"]}
            | {skins[s]["skeleton"] for s in used if "skeleton" in skins[s]})
    return {j for s, skin in enumerate(skins) if s not in index for j in skin["joints"]} - kept


def _dead_joints(document: dict, freed: set[int]) -> set[int]:
    """The freed joints that, with everything below them, carry nothing (no mesh, camera,
    extension, extras or child that does): they only moved the removed skins' vertices."""
    nodes = document["nodes"]
    dead: set[int] = set()
    for n in _post_order(document):
        node = nodes[n]
        if n in freed and not ({"mesh", "camera", "extensions", "extras"} & node.keys()) \
                and all(c in dead for c in node.get("children", [])):
            dead.add(n)
    return dead


def _post_order(document: dict) -> list[int]:
    nodes = document["nodes"]
    order, stack, seen = [], [(n, False) for n in range(len(nodes))], set()
    while stack:
        n, expanded = stack.pop()
        if expanded:
            order.append(n)
        elif n not in seen:
            seen.add(n)
            stack.append((n, True))
            stack.extend((c, False) for c in nodes[n].get("children", []))
    return order


def _drop_nodes(document: dict, dead: set[int]) -> None:
    """Remove the ``dead`` nodes (no channel, skin or mesh refers to them any more) and
    renumber every node reference."""
    if not dead:
        return
    nodes = document["nodes"]
    index = {}
    for n in range(len(nodes)):
        if n not in dead:
            index[n] = len(index)
    for node in nodes:
        if "children" in node:
            node["children"] = [index[c] for c in node["children"] if c not in dead]
            if not node["children"]:
                del node["children"]
    for scene in document.get("scenes") or []:
        if "nodes" in scene:
            scene["nodes"] = [index[n] for n in scene["nodes"] if n not in dead]
    for skin in document.get("skins") or []:
        skin["joints"] = [index[j] for j in skin["joints"]]
        if "skeleton" in skin:
            skin["skeleton"] = index[skin["skeleton"]]
    for animation in document.get("animations") or []:
        for channel in animation["channels"]:
            if "node" in channel["target"]:
                channel["target"]["node"] = index[channel["target"]["node"]]
    document["nodes"] = [node for n, node in enumerate(nodes) if n not in dead]


def _root(document: dict) -> dict:
    return document["extensions"][EXTENSION]


# ---------------------------------------------------------------- buffer layout

@dataclass(frozen=True)
class _Block:
    """Data for a new bufferView (``fields``: its target, byteStride) that each holder
    (an accessor or sparse block, or a sequence) names; with several holders, holder i
    reads the i-th equal part (byteOffset)."""

    data: bytes
    holders: list[dict]
    target: int | None = None
    stride: int | None = None

    @property
    def fields(self) -> dict:
        return {key: value for key, value in (("byteStride", self.stride), ("target", self.target))
                if value is not None}


class _Packer:
    """The document's one new buffer: the bufferViews still referenced (after accessors
    nobody references are dropped), copied in order, then new data, each 4-byte
    aligned.  Linear in the size of the data: one list of chunks and a running offset."""

    def __init__(self, document: dict, buffers: list[bytes]):
        self.document = document
        self._chunks: list[bytes | memoryview] = []
        self._length = 0
        self._views: list[dict] = []
        self._pending: list[_Block] = []
        _drop_unused_accessors(document)
        old_views = document.get("bufferViews") or []
        used = sorted(_view_users(document))
        remap = {}
        for old in used:
            view = old_views[old]
            data = memoryview(buffers[view["buffer"]])
            start = view.get("byteOffset", 0)
            fields = {k: v for k, v in view.items() if k not in ("buffer", "byteOffset", "byteLength")}
            remap[old] = self._add(data[start:start + view["byteLength"]], fields)
        for holder, key in _view_references(document):
            holder[key] = remap[holder[key]]

    def pending(self, block: _Block) -> None:
        """New data in a view of its own, named by each of the block's holders."""
        self._pending.append(block)

    def _add(self, data, fields: dict) -> int:
        self._views.append({"buffer": 0, "byteOffset": self._length, "byteLength": len(data), **fields})
        pad = -len(data) % 4
        self._chunks += [data, b"\0" * pad]
        self._length += len(data) + pad
        return len(self._views) - 1

    def finish(self) -> tuple[dict, bytes]:
        for block in self._pending:
            view = self._add(block.data, block.fields)
            for i, holder in enumerate(block.holders):
                holder["bufferView"] = view
                if block.stride and i:
                    holder["byteOffset"] = i * len(block.data) // len(block.holders)
        binary = b"".join(self._chunks)
        self.document["bufferViews"] = self._views
        self.document["buffers"] = [{"byteLength": len(binary)}]
        if not self._views:
            del self.document["bufferViews"]
        return self.document, binary


def _accessor_references(document: dict) -> Iterator[tuple[dict, str | int]]:
    """(holder, key) of every accessor index in the document (core glTF, mesh GPU
    instancing)."""
    for mesh in document.get("meshes") or []:
        for primitive in mesh["primitives"]:
            attributes = primitive["attributes"]
            yield from ((attributes, key) for key in attributes)
            if "indices" in primitive:
                yield primitive, "indices"
            for target in primitive.get("targets") or []:
                yield from ((target, key) for key in target)
    for skin in document.get("skins") or []:
        if "inverseBindMatrices" in skin:
            yield skin, "inverseBindMatrices"
    for animation in document.get("animations") or []:
        for sampler in animation["samplers"]:
            yield sampler, "input"
            yield sampler, "output"
    for node in document.get("nodes") or []:
        instancing = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
        if isinstance(instancing, dict):
            attributes = instancing.get("attributes") or {}
            yield from ((attributes, key) for key in attributes)


def _view_references(document: dict) -> Iterator[tuple[dict, str]]:
    """(holder, "bufferView") of every bufferView index in the document that is set."""
    for accessor in document.get("accessors") or []:
        if accessor.get("bufferView") is not None:
            yield accessor, "bufferView"
        for part in ("indices", "values"):
            block = (accessor.get("sparse") or {}).get(part)
            if block is not None and block.get("bufferView") is not None:
                yield block, "bufferView"
    for image in document.get("images") or []:
        if "bufferView" in image:
            yield image, "bufferView"
    for sequence in ((document.get("extensions") or {}).get(EXTENSION) or {}).get("sequences") or []:
        if sequence.get("bufferView") is not None:
            yield sequence, "bufferView"


def _view_users(document: dict) -> set[int]:
    return {holder[key] for holder, key in _view_references(document)}


def _drop_unused_accessors(document: dict) -> None:
    accessors = document.get("accessors") or []
    references = list(_accessor_references(document))
    used = sorted({holder[key] for holder, key in references})
    index = {old: new for new, old in enumerate(used)}
    for holder, key in references:
        holder[key] = index[holder[key]]
    if used:
        document["accessors"] = [accessors[a] for a in used]
    else:
        document.pop("accessors", None)


# ---------------------------------------------------------------- reading

def decode(data: bytes, source: str = "glTF", limits: Limits | None = None) -> tuple[dict, bytes]:
    """The plain glTF (document, binary) of an extension ``.glb``: every accessor, morph
    target and weights channel the extension defines written out, the streams and the
    extension removed.  ``limits``: as for ``meshseq_format.decode``."""
    document, binary = gltf.parse_container(data, source, limits)
    with _malformed(source):
        return _Restorer(document, binary, source, limits=limits).restore()


def stream(data: bytes, source: str = "glTF") -> bytes:
    """The ``.msq`` stream of an extension ``.glb`` with exactly one."""
    document, binary = gltf.parse_container(data, source)
    with _malformed(source):
        restorer = _Restorer(document, binary, source, decode_streams=False)
        if len(restorer.sequences) != 1:
            raise InputFormatError(f"{source}: {len(restorer.sequences)} {EXTENSION} sequences; one is needed")
        return restorer.stream_bytes(0)


def sequence(data: bytes, source: str = "glTF", limits: Limits | None = None) -> MeshSequence:
    """The decoded stream of an extension ``.glb`` with exactly one: every range's
    frames, one after the other.  ``limits``: as for ``meshseq_format.decode``."""
    document, binary = gltf.parse_container(data, source, limits)
    with _malformed(source):
        restorer = _Restorer(document, binary, source, decode_streams=False, limits=limits)
        if len(restorer.sequences) != 1:
            raise InputFormatError(f"{source}: {len(restorer.sequences)} {EXTENSION} sequences; one is needed")
        return restorer.decode_stream(0)


def uses_extension(data: bytes) -> bool:
    """Whether glTF/GLB bytes list the extension in ``extensionsUsed``."""
    try:
        document, _ = gltf.parse_container(data, "glTF")
    except (InputFormatError, LimitExceededError):
        return False
    return _lists_extension(document)


def _lists_extension(document) -> bool:
    used = document.get("extensionsUsed") if isinstance(document, dict) else None
    return isinstance(used, list) and EXTENSION in used


@contextlib.contextmanager
def _malformed(source: str) -> Iterator[None]:
    """A JSON value of the wrong type or shape somewhere is an ``InputFormatError``."""
    try:
        yield
    except (KeyError, TypeError, AttributeError, IndexError, ValueError) as err:
        raise InputFormatError(f"{source}: malformed glTF ({type(err).__name__}: {err})") from err


def _is_index(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


class _Restorer:
    """An extension document read and checked: its sequences and covered primitives;
    ``restore`` writes out what the extension defines."""

    def __init__(self, document: dict, binary: bytes | None, source: str, *, keep_stream: bool = False,
                 decode_streams: bool = True, limits: Limits | None = None):
        self.document, self.binary, self.source, self.keep_stream = document, binary, source, keep_stream
        self.limits = limits
        root = (document.get("extensions") or {}).get(EXTENSION)
        if not isinstance(root, dict) or not isinstance(root.get("sequences"), list) or not root["sequences"]:
            raise self.fail(f"the glTF object has no {EXTENSION} sequences")
        if binary is None or len(document.get("buffers") or []) != 1 or "uri" in document["buffers"][0]:
            raise self.fail(f"{EXTENSION} is read from a .glb with one buffer, its binary chunk")
        self.sequences = root["sequences"]
        for s, seq in enumerate(self.sequences):
            if not isinstance(seq, dict) or not _is_index(seq.get("bufferView")):
                raise self.fail(f"{EXTENSION}.sequences[{s}] needs an integer bufferView")
            if seq.get("interpolation", "LINEAR") not in INTERPOLATIONS:
                raise self.fail(f"{EXTENSION}.sequences[{s}]: interpolation must be LINEAR or STEP")
        self._check_views()
        self.decoded = [self.decode_stream(s) for s in range(len(self.sequences))] if decode_streams else []

    def fail(self, message: str) -> InputFormatError:
        return InputFormatError(f"{self.source}: {message}")

    def _check_views(self) -> None:
        for i, view in enumerate(self.document.get("bufferViews") or []):
            start, length = view.get("byteOffset", 0), view.get("byteLength")
            if view.get("buffer") != 0 or not _is_index(start) or not _is_index(length) \
                    or start + length > len(self.binary):
                raise self.fail(f"bufferViews[{i}] lies outside the binary chunk ({len(self.binary)} bytes)")

    def stream_bytes(self, s: int) -> bytes:
        view = self.sequences[s]["bufferView"]
        views = self.document.get("bufferViews") or []
        if view >= len(views):
            raise self.fail(f"{EXTENSION}.sequences[{s}] names bufferViews[{view}], which does not exist")
        start = views[view].get("byteOffset", 0)
        return bytes(self.binary[start:start + views[view]["byteLength"]])

    def decode_stream(self, s: int) -> MeshSequence:
        try:
            return decoder.decode(self.stream_bytes(s), self.limits)
        except StreamError as exc:
            raise type(exc)(f"{self.source}: bufferViews[{self.sequences[s]['bufferView']}]: {exc}") from exc

    # ------------------------------------------------------------ restore

    def restore(self) -> tuple[dict, bytes]:
        document = self.document
        covered = self._covered()
        fallback = any("targets" in primitive for _, _, primitive, _, _ in covered)
        blocks: list[_Block] = []
        if not fallback:
            for label, _mesh_index, primitive, s, k in covered:
                blocks += self._fill(label, primitive, self.decoded[s], k)
            for s in range(len(self.sequences)):
                blocks += self._weights(s, covered)
        if not self.keep_stream:
            for _, _, primitive, _, _ in covered:
                del primitive["extensions"][EXTENSION]
                if not primitive["extensions"]:
                    del primitive["extensions"]
            del document["extensions"][EXTENSION]
            if not document["extensions"]:
                del document["extensions"]
        for key in ("extensionsUsed", "extensionsRequired"):
            if key == "extensionsUsed" and self.keep_stream:
                continue
            names = [name for name in document.get(key) or [] if name != EXTENSION]
            if names:
                document[key] = names
            else:
                document.pop(key, None)
        packer = _Packer(document, [self.binary])
        for block in blocks:
            packer.pending(block)
        return packer.finish()

    def _covered(self) -> list[tuple[str, int, dict, int, int]]:
        """(label, mesh, primitive, sequence, submesh) of every covered primitive, checked:
        whole meshes, one sequence each, sub-meshes inside the stream's table."""
        out = []
        for m, mesh in enumerate(self.document.get("meshes") or []):
            found = []
            for p, primitive in enumerate(mesh["primitives"]):
                ext = (primitive.get("extensions") or {}).get(EXTENSION)
                if ext is None:
                    continue
                label = f"meshes[{m}].primitives[{p}]"
                if not isinstance(ext, dict) or not _is_index(ext.get("sequence")) or not _is_index(ext.get("submesh")):
                    raise self.fail(f"{label}.extensions.{EXTENSION} needs integer sequence and submesh")
                if ext["sequence"] >= len(self.sequences):
                    raise self.fail(f"{label}: sequence {ext['sequence']}, the file has {len(self.sequences)}")
                found.append((label, m, primitive, ext["sequence"], ext["submesh"]))
            if found and (len(found) != len(mesh["primitives"]) or len({f[3] for f in found}) != 1):
                raise self.fail(f"meshes[{m}]: {EXTENSION} covers all of a mesh's primitives, from one sequence")
            out += found
        if not out:
            raise self.fail(f"no primitive uses {EXTENSION}")
        for label, _, _, s, k in out:
            if self.decoded:
                n = len(self.decoded[s].submeshes or (None,))
                if k >= n:
                    raise self.fail(f"{label}: submesh {k}, the stream has {n}")
        return out

    def _fill(self, label: str, primitive: dict, seq: MeshSequence, k: int) -> list:
        """The data of the primitive's POSITION, NORMAL, indices and (new) morph targets."""
        sub = (seq.submeshes or _whole(seq))[k]
        accessors = self.document.get("accessors") or []
        frames = seq.positions[:, sub.vertex_start:sub.vertex_start + sub.vertex_count]
        faces = seq.faces[sub.face_start:sub.face_start + sub.face_count] - sub.vertex_start
        attributes = primitive["attributes"]
        out = []
        position = self._accessor(accessors, attributes.get("POSITION"), label, "POSITION", len(frames[0]))
        out.append(_Block(frames[0].tobytes(), [position], _ARRAY_BUFFER))
        deltas = frames - frames[0]
        accessors = self.document.setdefault("accessors", accessors)
        targets = [{"POSITION": a} for a in self._target_accessors(accessors, deltas, bounds=True)]
        out.append(_Block(deltas.tobytes(), [accessors[t["POSITION"]] for t in targets], _ARRAY_BUFFER, 12))
        if "NORMAL" in attributes:
            normal = self._accessor(accessors, attributes["NORMAL"], label, "NORMAL", len(frames[0]))
            normals = vertex_normals(frames, faces)
            out.append(_Block(normals[0].tobytes(), [normal], _ARRAY_BUFFER))
            normal_deltas = normals - normals[0]
            for target, a in zip(targets, self._target_accessors(accessors, normal_deltas, bounds=False)):
                target["NORMAL"] = a
            out.append(_Block(normal_deltas.tobytes(), [accessors[t["NORMAL"]] for t in targets], _ARRAY_BUFFER, 12))
        if "indices" in primitive:
            accessor = accessors[primitive["indices"]] if _is_index(primitive["indices"]) \
                and primitive["indices"] < len(accessors) else None
            dtype = _INDEX_DTYPES.get(accessor.get("componentType")) if accessor else None
            if dtype is None or accessor.get("type") != "SCALAR" or accessor.get("count") != faces.size \
                    or (faces.size and faces.max() > np.iinfo(dtype).max):
                raise self.fail(f"accessors[{primitive['indices']}] ({label}) must be {faces.size} unsigned "
                                f"SCALAR indices to hold the stream's data")
            out.append(_Block(faces.astype(dtype).tobytes(), [accessor], _ELEMENT_ARRAY_BUFFER))
        elif sub.face_count:
            raise self.fail(f"{label} needs an indices accessor for its {sub.face_count} triangles")
        primitive["targets"] = targets
        return out

    def _accessor(self, accessors: list, index, label: str, what: str, count: int) -> dict:
        if not _is_index(index) or index >= len(accessors):
            raise self.fail(f"{label}: {what} names accessors[{index}], which does not exist")
        accessor = accessors[index]
        if accessor.get("componentType") != _FLOAT or accessor.get("type") != "VEC3" \
                or accessor.get("count") != count or "sparse" in accessor:
            raise self.fail(f"accessors[{index}] ({label}) must be {count} float VEC3 to hold the stream's data")
        accessor.pop("byteOffset", None)
        return accessor

    @staticmethod
    def _target_accessors(accessors: list, deltas: np.ndarray, bounds: bool) -> list[int]:
        first = len(accessors)
        low, high = (deltas.min(axis=1).tolist(), deltas.max(axis=1).tolist()) if bounds else (None, None)
        for j in range(len(deltas)):
            accessor = {"componentType": _FLOAT, "count": deltas.shape[1], "type": "VEC3"}
            if bounds:
                accessor["min"], accessor["max"] = low[j], high[j]
            accessors.append(accessor)
        return list(range(first, len(accessors)))

    def _weights(self, s: int, covered: list) -> list:
        """Each range's weights channels (one per node drawing the sequence's meshes) in
        its animation, created if the range names none."""
        document, seq = self.document, self.decoded[s]
        meshes = {m for _, m, _, seq_index, _ in covered if seq_index == s}
        nodes = [n for n, node in enumerate(document.get("nodes") or []) if node.get("mesh") in meshes]
        ranges = self.sequences[s].get("ranges")
        if not isinstance(ranges, list) or not ranges:
            raise self.fail(f"{EXTENSION}.sequences[{s}] needs ranges")
        counts = [r.get("frames") if isinstance(r, dict) else None for r in ranges]
        if not all(_is_index(c) and c >= 1 for c in counts) or sum(counts) != seq.n_frames:
            raise self.fail(f"{EXTENSION}.sequences[{s}]: the ranges' frames must be integers >= 1 that add "
                            f"up to the stream's {seq.n_frames} frames")
        animations = document.setdefault("animations", [])
        interpolation = self.sequences[s].get("interpolation", "LINEAR")
        times, first, out, named = seq.frame_times(), 0, [], set()
        total = seq.n_frames
        for r, entry in enumerate(ranges):
            count, start = entry["frames"], entry.get("start", 0)
            if not isinstance(start, (int, float)) or isinstance(start, bool) or not math.isfinite(start):
                raise self.fail(f"{EXTENSION}.sequences[{s}].ranges[{r}]: start must be a number")
            a = entry.get("animation")
            if a is None:
                a = len(animations)
                animation = {"channels": [], "samplers": []}
                if isinstance(entry.get("name"), str) and entry["name"]:
                    animation["name"] = entry["name"]
                animations.append(animation)
                entry["animation"] = a
                entry.pop("name", None)
            elif not _is_index(a) or a >= len(animations) or a in named:
                raise self.fail(f"{EXTENSION}.sequences[{s}].ranges[{r}]: animation {a!r} does not exist "
                                f"or has two ranges")
            named.add(a)
            animation = animations[a]
            if any(c["target"].get("path") == "weights" and c["target"].get("node") in nodes
                   for c in animation["channels"]):
                raise self.fail(f"animations[{a}] already animates the weights of a node {EXTENSION} covers")
            if start < 0:
                raise self.fail(f"{EXTENSION}.sequences[{s}].ranges[{r}]: the animation starts before 0 s")
            try:
                keys = gltf.key_times(start + times[first:first + count] - times[first])
            except InvalidSequenceError as err:
                raise self.fail(f"{EXTENSION}.sequences[{s}].ranges[{r}]: {err}") from err
            # key k selects frame first + k; a closing key repeats the last frame
            frame = first + np.minimum(np.arange(len(keys)), count - 1)
            ones = np.arange(len(keys), dtype=np.int64) * total + frame
            if len(keys) * total >= 1 << 32:
                raise self.fail(f"{EXTENSION}.sequences[{s}]: {len(keys)} x {total} weights exceed a glTF accessor")
            time_accessor = {"componentType": _FLOAT, "count": len(keys), "type": "SCALAR",
                             "min": [float(keys[0])], "max": [float(keys[-1])]}
            indices, values = {"componentType": _UNSIGNED_INT}, {}
            weight_accessor = {"componentType": _FLOAT, "count": len(keys) * total, "type": "SCALAR",
                               "sparse": {"count": len(keys), "indices": indices, "values": values}}
            accessors = document.setdefault("accessors", [])
            accessors += [time_accessor, weight_accessor]
            for n in nodes:
                animation["channels"].append({"sampler": len(animation["samplers"]),
                                              "target": {"node": n, "path": "weights"}})
                animation["samplers"].append({"input": len(accessors) - 2, "output": len(accessors) - 1,
                                              "interpolation": interpolation})
            out += [_Block(keys.tobytes(), [time_accessor]), _Block(ones.astype("<u4").tobytes(), [indices]),
                    _Block(np.ones(len(keys), "<f4").tobytes(), [values])]
            first += count
        return out


def vertex_normals(frames: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(T, V, 3) float32 vertex normals of each frame (the spec's rule: the normalised sum
    of the unnormalised normals cross(b - a, c - a) of the triangles using the vertex,
    (0, 0, 1) where that sum is zero)."""
    n_frames, n_vertices = frames.shape[:2]
    out = np.zeros((n_frames, n_vertices, 3), dtype=np.float32)
    out[..., 2] = 1
    if not len(faces):
        return out
    corners = faces.ravel()
    order = np.argsort(corners, kind="stable")
    vertices, group_starts = np.unique(corners[order], return_index=True)
    face_of_corner = order // 3
    step = max(1, _NORMAL_CHUNK // len(corners))
    for t0 in range(0, n_frames, step):
        p = frames[t0:t0 + step].astype(np.float64)
        a, b, c = p[:, faces[:, 0]], p[:, faces[:, 1]], p[:, faces[:, 2]]
        face_normals = np.cross(b - a, c - a)
        sums = np.add.reduceat(face_normals[:, face_of_corner], group_starts, axis=1)
        length = np.linalg.norm(sums, axis=2, keepdims=True)
        unit = np.where(length > 0, sums / np.where(length > 0, length, 1), [0.0, 0.0, 1.0])
        out[t0:t0 + step, vertices] = unit
    return out


# ---------------------------------------------------------------- registry

def _load(path: str, *, fps: float | None = None, progress: Progress | None = None,
          limits: Limits | None = None) -> MeshSequence:
    seq = sequence(read_file(path, (limits or DEFAULT_LIMITS).max_input_bytes), path, limits)
    return dataclasses.replace(seq, fps=fps) if fps is not None else seq


def _save(seq: MeshSequence, path: str, *, options: EncodeOptions | None = None, fallback: bool = False,
          interpolation: str = "LINEAR", progress: Progress | None = None) -> None:
    write_atomically(path, encode(seq, options, fallback=fallback, interpolation=interpolation, progress=progress))


def _sniff(file: BinaryIO) -> bool:
    """A GLB whose JSON chunk lists the extension in ``extensionsUsed``."""
    header = file.read(20)
    if len(header) < 20 or header[:4] != b"glTF":  # GLB header, then the JSON chunk's header
        return False
    length, kind = struct.unpack_from("<II", header, 12)
    if kind != 0x4E4F534A or 20 + length > os.fstat(file.fileno()).st_size:   # read() would allocate length
        return False
    try:
        return _lists_extension(json.loads(file.read(length).decode("utf-8").rstrip(" \x00")))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return False


register(FormatSpec("msq.glb", (".msq.glb",), load=_load, save=_save, sniff=_sniff, load_options=("limits",),
                    save_options=("options", "fallback", "interpolation")))
