"""glTF 2.0 import: tiny files built here with pygltflib whose poses are worked out by
hand, and the Khronos sample assets in ../shared/data (counts from SOURCES.md, frame 0
against trimesh's world-space load)."""

from __future__ import annotations

import base64
import json
import math
import warnings

import numpy as np
import pygltflib
import pytest

import meshseq_converters
import meshseq_format as ms
from meshseq_converters import gltf
from meshseq_format.errors import InputFormatError
from tests.conftest import shared_path

from .helpers import canonical_faces

FLOAT, USHORT, SHORT = 5126, 5123, 5122


class Builder:
    """Accumulates one binary buffer and the accessors into it."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0"), scene=0)

    def view(self, data: bytes, stride: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        self.doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(self.blob),
                                                         byteLength=len(data), byteStride=stride))
        self.blob += data
        return len(self.doc.bufferViews) - 1

    def accessor(self, array, type_: str, ctype: int = FLOAT, normalized: bool = False,
                 stride: int | None = None, **extra) -> int:
        array = np.asarray(array)
        dtype = {FLOAT: "<f4", USHORT: "<u2", SHORT: "<i2"}[ctype]
        rows = np.atleast_2d(array.astype(dtype))
        if array.ndim == 1 and type_ == "SCALAR":
            rows = rows.T
        if stride is None:
            data = rows.tobytes()
        else:  # pad every element out to ``stride`` bytes
            pad = stride - rows.shape[1] * rows.dtype.itemsize
            data = b"".join(r.tobytes() + b"\xee" * pad for r in rows)
        acc = pygltflib.Accessor(bufferView=self.view(data, stride), componentType=ctype, count=len(rows),
                                 type=type_, normalized=normalized or None, **extra)
        if ctype == FLOAT and type_ in ("SCALAR", "VEC3"):
            acc.min = rows.min(axis=0).tolist()
            acc.max = rows.max(axis=0).tolist()
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def save(self, path) -> str:
        self.doc.buffers = [pygltflib.Buffer(byteLength=len(self.blob))]
        if str(path).endswith(".glb"):
            self.doc.set_binary_blob(bytes(self.blob))
            self.doc.save_binary(str(path))
        else:
            self.doc.buffers[0].uri = ("data:application/octet-stream;base64,"
                                       + base64.b64encode(bytes(self.blob)).decode())
            self.doc.save_json(str(path))
        return str(path)


TRIANGLE = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]


def triangle_mesh(b: Builder, name: str = "tri", targets=None, weights=None, **attrs) -> int:
    attributes = pygltflib.Attributes(POSITION=b.accessor(TRIANGLE, "VEC3"), **attrs)
    prim = pygltflib.Primitive(attributes=attributes, indices=b.accessor([0, 1, 2], "SCALAR", USHORT))
    if targets:
        prim.targets = [{"POSITION": b.accessor(t, "VEC3")} for t in targets]
    b.doc.meshes.append(pygltflib.Mesh(name=name, primitives=[prim], weights=weights))
    return len(b.doc.meshes) - 1


def channel(b: Builder, anim: pygltflib.Animation, node: int, path: str, keys, values, interpolation: str):
    width = {"weights": "SCALAR", "rotation": "VEC4"}.get(path, "VEC3")
    values = np.asarray(values, dtype=np.float64)
    sampler = pygltflib.AnimationSampler(input=b.accessor(np.asarray(keys, float), "SCALAR"),
                                         output=b.accessor(values.reshape(-1) if width == "SCALAR" else values,
                                                           width),
                                         interpolation=interpolation)
    anim.samplers.append(sampler)
    anim.channels.append(pygltflib.AnimationChannel(
        sampler=len(anim.samplers) - 1, target=pygltflib.AnimationChannelTarget(node=node, path=path)))


# --------------------------------------------------------------------------- morph targets


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_morph_weights_linear_by_hand(tmp_path, suffix):
    b = Builder()
    # target 0 lifts every vertex by z = 1; target 1 moves vertex 1 by x = +1
    mesh = triangle_mesh(b, targets=[[[0, 0, 1]] * 3, [[0, 0, 0], [1, 0, 0], [0, 0, 0]]], weights=[0.0, 0.0])
    b.doc.nodes = [pygltflib.Node(name="N", mesh=mesh, translation=[10, 0, 0])]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    anim = pygltflib.Animation(name="wave")
    channel(b, anim, 0, "weights", [0, 1, 2], [[0, 0], [1, 0], [0.5, 1]], "LINEAR")
    b.doc.animations = [anim]
    seq = gltf.load(b.save(tmp_path / f"m{suffix}"), fps=4)
    # duration 2 s at 4 fps: floor(8) + 1 = 9 frames at 0, 0.25, ..., 2
    assert seq.n_frames == 9 and seq.fps == 4 and seq.times is None
    assert seq.faces.tolist() == [[0, 1, 2]]
    assert seq.submeshes == (ms.SubMesh("N", 0, 3, 0, 1, "tri", 0),)
    hand = {0: (0, 0), 1: (0.25, 0), 4: (1, 0), 6: (0.75, 0.5), 8: (0.5, 1)}
    for frame, (w0, w1) in hand.items():
        expected = [[10, 0, w0], [11 + w1, 0, w0], [10, 1, w0]]
        np.testing.assert_allclose(seq.positions[frame], expected, atol=1e-6)
    # the dispatch table knows the suffix
    np.testing.assert_array_equal(meshseq_converters.load(tmp_path / f"m{suffix}", fps=4).positions, seq.positions)


def test_static_node_weights_override_mesh_weights_and_no_animation_gives_one_frame(tmp_path):
    b = Builder()
    mesh = triangle_mesh(b, targets=[[[0, 0, 1]] * 3], weights=[0.25])
    b.doc.nodes = [pygltflib.Node(mesh=mesh), pygltflib.Node(mesh=mesh)]
    b.doc.scenes = [pygltflib.Scene(nodes=[0, 1])]
    path = b.save(tmp_path / "w.gltf")
    doc = json.loads(open(path).read())
    doc["nodes"][0]["weights"] = [0.5]  # pygltflib's Node has no weights field
    open(path, "w").write(json.dumps(doc))
    seq = gltf.load(path)
    assert seq.n_frames == 1 and seq.n_vertices == 6
    np.testing.assert_allclose(seq.positions[0, :3, 2], 0.5)
    np.testing.assert_allclose(seq.positions[0, 3:, 2], 0.25)
    assert seq.faces.tolist() == [[0, 1, 2], [3, 4, 5]]


# --------------------------------------------------------------------------- samplers


def test_step_and_cubicspline_translation_by_hand(tmp_path):
    b = Builder()
    mesh = triangle_mesh(b)
    b.doc.nodes = [pygltflib.Node(name="cubic", mesh=mesh), pygltflib.Node(name="step", mesh=mesh)]
    b.doc.scenes = [pygltflib.Scene(nodes=[0, 1])]
    anim = pygltflib.Animation()
    # CUBICSPLINE keys 0 and 2 (interval 2): (in-tangent, value, out-tangent) per key
    channel(b, anim, 0, "translation", [0, 2],
            [[0, 0, 0], [0, 0, 0], [1, 0, 0], [-2, 0, 0], [1, 0, 0], [0, 0, 0]], "CUBICSPLINE")
    channel(b, anim, 1, "translation", [0, 1], [[0, 0, 0], [2, 0, 0]], "STEP")
    b.doc.animations = [anim]
    seq = gltf.load(b.save(tmp_path / "s.glb"), fps=2)
    assert seq.n_frames == 5  # t = 0, 0.5, 1, 1.5, 2
    cubic_x = seq.positions[:, 0, 0]
    # s = 0.25: h00 = 0.84375, h10 = 0.140625, h01 = 0.15625, h11 = -0.046875, tangents x 2
    # x = 0.140625*2*1 + 0.15625*1 + (-0.046875)*2*(-2) = 0.625
    # s = 0.5: x = 0.125*2*1 + 0.5*1 + (-0.125)*2*(-2) = 1.25
    np.testing.assert_allclose(cubic_x, [0, 0.625, 1.25, cubic_x[3], 1], atol=1e-6)
    s = 0.75
    h10, h01, h11 = s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    assert cubic_x[3] == pytest.approx(h10 * 2 + h01 + h11 * 2 * -2, abs=1e-6)
    # STEP holds the earlier key; after the last key (1 s) it is clamped
    np.testing.assert_allclose(seq.positions[:, 3, 0], [0, 0, 2, 2, 2], atol=1e-6)


def test_cubicspline_weights_and_an_animation_that_starts_late(tmp_path):
    b = Builder()
    mesh = triangle_mesh(b, targets=[[[0, 0, 1]] * 3])
    b.doc.nodes = [pygltflib.Node(mesh=mesh)]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    other, anim = pygltflib.Animation(name="other"), pygltflib.Animation(name="late")
    channel(b, other, 0, "weights", [0, 10], [[0], [1]], "LINEAR")
    # keys 0.5 and 1.5 (interval 1): (in, value, out) = (0, 0, 2) then (0, 1, 0)
    channel(b, anim, 0, "weights", [0.5, 1.5], [[0], [0], [2], [0], [1], [0]], "CUBICSPLINE")
    b.doc.animations = [other, anim]
    path = b.save(tmp_path / "c.gltf")
    for pick in ("late", 1):
        seq = gltf.load(path, fps=2, animation=pick)
        np.testing.assert_allclose(seq.times, [0.5, 1.0, 1.5])
        # s = 0.5: h10 * 1 * 2 + h01 * 1 = 0.125 * 2 + 0.5
        np.testing.assert_allclose(seq.positions[:, 0, 2], [0, 0.75, 1], atol=1e-6)
    assert gltf.load(path, fps=2).n_frames == 21  # the first animation by default: 0 .. 10 s
    with pytest.raises(InputFormatError, match="no animation named 'nope'"):
        gltf.load(path, animation="nope")


def test_sampler_function_clamps_and_slerps():
    keys = np.array([1.0, 2.0])
    values = np.array([[0.0], [4.0]])
    np.testing.assert_allclose(gltf.sample([0.0, 1.25, 3.0], keys, values, "LINEAR"), [[0], [1], [4]])
    np.testing.assert_allclose(gltf.sample([0.0, 1.99, 2.0, 5.0], keys, values, "STEP"), [[0], [0], [4], [4]])
    half = math.sqrt(0.5)
    # identity -> 180 degrees about z, given un-normalised (scaled by 2): halfway is 90 degrees
    q = gltf.sample([1.5], keys, np.array([[0, 0, 0, 2.0], [0, 0, 2.0, 0]]), "LINEAR", rotation=True)
    np.testing.assert_allclose(q, [[0, 0, half, half]], atol=1e-12)
    # shortest path: -q is the same rotation
    q = gltf.sample([1.5], keys, np.array([[0, 0, 0, 1.0], [0, 0, -half, -half]]), "LINEAR", rotation=True)
    np.testing.assert_allclose(q, [[0, 0, math.sin(math.pi / 8), math.cos(math.pi / 8)]], atol=1e-12)


# --------------------------------------------------------------------------- skinning


def test_two_joint_skin_rotating_90_degrees_by_hand(tmp_path):
    b = Builder()
    positions = [[0, 0, 0], [0, 2, 0], [1, 1, 0]]
    attributes = pygltflib.Attributes(
        POSITION=b.accessor(positions, "VEC3"),
        JOINTS_0=b.accessor([[0, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]], "VEC4", USHORT),
        WEIGHTS_0=b.accessor([[1, 0, 0, 0], [1, 0, 0, 0], [0.5, 0, 0, 0]], "VEC4"))
    # vertex 2's second influence comes from a second set
    attributes.JOINTS_1 = b.accessor([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]], "VEC4", USHORT)
    attributes.WEIGHTS_1 = b.accessor([[0, 0, 0, 0], [0, 0, 0, 0], [0.5, 0, 0, 0]], "VEC4")
    b.doc.meshes = [pygltflib.Mesh(name="arm", primitives=[pygltflib.Primitive(attributes=attributes)])]
    ibm = np.stack([np.eye(4), np.eye(4)])
    ibm[1, 1, 3] = -1  # joint 1 sits at y = 1 in the bind pose
    b.doc.skins = [pygltflib.Skin(joints=[1, 2],
                                  inverseBindMatrices=b.accessor(ibm.transpose(0, 2, 1).reshape(2, 16), "MAT4"))]
    # the skinned mesh node's own transform does not apply (glTF 2.0 section 3.7.3)
    b.doc.nodes = [pygltflib.Node(name="skinned", mesh=0, skin=0, translation=[100, 0, 0]),
                   pygltflib.Node(name="root", children=[2]),
                   pygltflib.Node(name="elbow", translation=[0, 1, 0])]
    b.doc.scenes = [pygltflib.Scene(nodes=[0, 1])]
    half = math.sqrt(0.5)
    anim = pygltflib.Animation()
    channel(b, anim, 2, "rotation", [0, 1], [[0, 0, 0, 1], [0, 0, half, half]], "LINEAR")
    b.doc.animations = [anim]
    path = b.save(tmp_path / "skin.gltf")
    assert "JOINTS_1" in json.loads(open(path).read())["meshes"][0]["primitives"][0]["attributes"]
    seq = gltf.load(path, fps=2)
    assert seq.n_frames == 3
    assert seq.faces.tolist() == [[0, 1, 2]]  # non-indexed: 0..n-1
    np.testing.assert_allclose(seq.positions[0], positions, atol=1e-6)
    # t = 1: elbow = T(0,1,0) Rz(90): (0,2,0) -> IBM (0,1,0) -> R (-1,0,0) -> T (-1,1,0);
    # (1,1,0) half root (1,1,0), half elbow: (1,0,0) -> (0,1,0) -> (0,2,0) => (0.5,1.5,0)
    np.testing.assert_allclose(seq.positions[2], [[0, 0, 0], [-1, 1, 0], [0.5, 1.5, 0]], atol=1e-6)
    # t = 0.5: slerp gives 45 degrees: (0,1,0) -> (-h, h, 0); (1,0,0) -> (h, h, 0)
    np.testing.assert_allclose(seq.positions[1], [[0, 0, 0], [-half, 1 + half, 0],
                                                  [(1 + half) / 2, (1 + 1 + half) / 2, 0]], atol=1e-6)
    # local space: relative to the skinned mesh node, which sits at x = 100
    calls = []
    local = gltf.load(tmp_path / "skin.gltf", fps=2, space="local", progress=lambda d, t: calls.append((d, t)))
    np.testing.assert_allclose(local.positions, seq.positions - np.float32([100, 0, 0]), atol=1e-4)
    assert calls[-1] == (3, 3)


# --------------------------------------------------------------------------- accessors


def test_quantised_strided_positions_and_sparse_target(tmp_path):
    b = Builder()
    q = np.array([[0, 0, 0], [32767, 0, 0], [0, -32767, 16384]])
    pos = b.accessor(q, "VEC3", SHORT, normalized=True, stride=8)
    target = pygltflib.Accessor(componentType=FLOAT, count=3, type="VEC3", sparse=pygltflib.Sparse(
        count=1, indices=pygltflib.AccessorSparseIndices(bufferView=b.view(np.array([2], "<u2").tobytes()),
                                                 componentType=USHORT),
        values=pygltflib.AccessorSparseValues(bufferView=b.view(np.array([0, 0, 3], "<f4").tobytes()))))
    b.doc.accessors.append(target)
    target_index = len(b.doc.accessors) - 1
    prim = pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=pos), targets=[{"POSITION": target_index}],
                               mode=4)
    assert pos == 0
    b.doc.meshes = [pygltflib.Mesh(primitives=[prim], weights=[0.5])]
    b.doc.nodes = [pygltflib.Node(mesh=0, scale=[2, 2, 2])]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    b.doc.extensionsUsed = ["KHR_mesh_quantization"]
    seq = gltf.load(b.save(tmp_path / "q.glb"))
    expected = np.array([[0, 0, 0], [1, 0, 0], [0, -1, 16384 / 32767 + 0.5 * 3]]) * 2
    np.testing.assert_allclose(seq.positions[0], expected, atol=1e-6)


def test_non_triangle_primitives_are_skipped_with_a_warning_and_node_selects(tmp_path):
    b = Builder()
    tri = triangle_mesh(b, name="t")
    lines = pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=b.accessor(TRIANGLE, "VEC3")), mode=1)
    b.doc.meshes[tri].primitives.insert(0, lines)
    b.doc.nodes = [pygltflib.Node(name="a", mesh=tri, children=[1]), pygltflib.Node(name="b", mesh=tri,
                                                                                   translation=[0, 0, 5])]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    path = b.save(tmp_path / "l.gltf")
    with pytest.warns(UserWarning, match="mode 1"):
        seq = gltf.load(path)
    assert [(s.name, s.primitive, s.vertex_start) for s in seq.submeshes] == [("a", 1, 0), ("b", 1, 3)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        only_b = gltf.load(path, node="b")
    np.testing.assert_allclose(only_b.positions[0], np.array(TRIANGLE) + [0, 0, 5])
    with pytest.raises(InputFormatError, match="no node named"):
        gltf.load(path, node="zzz")


# --------------------------------------------------------------------------- errors


def test_truncated_glb_and_bad_json_and_overrunning_accessor(tmp_path):
    b = Builder()
    b.doc.nodes = [pygltflib.Node(mesh=triangle_mesh(b))]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    data = open(b.save(tmp_path / "ok.glb"), "rb").read()
    assert gltf.load(tmp_path / "ok.glb").n_vertices == 3
    for cut in (5, 20, len(data) - 1):
        (tmp_path / "cut.glb").write_bytes(data[:cut])
        with pytest.raises(InputFormatError, match="cut.glb.*truncated"):
            gltf.load(tmp_path / "cut.glb")
    (tmp_path / "bad.gltf").write_text('{"asset": {"version": "2.0"}, "nodes": [')
    with pytest.raises(InputFormatError, match="bad.gltf.*JSON"):
        meshseq_converters.load(tmp_path / "bad.gltf")
    b.doc.accessors[1].count = 2  # indices: a partial triangle
    with pytest.raises(InputFormatError, match="not a multiple of 3"):
        gltf.load(b.save(tmp_path / "partial.gltf"))
    b.doc.accessors[1].count = 3
    b.doc.accessors[0].count = 2  # index 2 now lies past the last vertex
    with pytest.raises(InputFormatError, match="vertex index 2 outside 0..1"):
        gltf.load(b.save(tmp_path / "index.gltf"))
    b.doc.accessors[0].count = 4  # POSITION now reads past its buffer view
    with pytest.raises(InputFormatError, match=r"over.gltf: accessors\[0\].*overrun"):
        gltf.load(b.save(tmp_path / "over.gltf"))


def test_external_buffer_and_unsupported_extensions(tmp_path):
    b = Builder()
    b.doc.nodes = [pygltflib.Node(mesh=triangle_mesh(b))]
    b.doc.scenes = [pygltflib.Scene(nodes=[0])]
    b.doc.buffers = [pygltflib.Buffer(byteLength=len(b.blob), uri="tri%20data.bin")]
    (tmp_path / "tri data.bin").write_bytes(bytes(b.blob))
    b.doc.save_json(str(tmp_path / "ext.gltf"))
    np.testing.assert_allclose(gltf.load(tmp_path / "ext.gltf").positions[0], TRIANGLE)
    (tmp_path / "tri data.bin").write_bytes(bytes(b.blob[:10]))
    with pytest.raises(InputFormatError, match=r"ext.gltf: buffers\[0\].*truncated"):
        gltf.load(tmp_path / "ext.gltf")
    (tmp_path / "tri data.bin").unlink()
    with pytest.raises(InputFormatError, match="cannot read external buffer"):
        gltf.load(tmp_path / "ext.gltf")
    b.doc.extensionsRequired = ["KHR_draco_mesh_compression"]
    b.doc.save_json(str(tmp_path / "draco.gltf"))
    with pytest.raises(InputFormatError, match="KHR_draco_mesh_compression"):
        gltf.load(tmp_path / "draco.gltf")
    (tmp_path / "types.gltf").write_text('{"asset": {"version": "2.0"}, "scenes": [{"nodes": 7}]}')
    with pytest.raises(InputFormatError, match="types.gltf"):
        gltf.load(tmp_path / "types.gltf")


# --------------------------------------------------------------------------- shared assets

# (file, V, triangles, sub-meshes, frames at 30 fps); frames = floor(duration * 30 + 1e-9) + 1
# over each first animation's key range (read from the files' sampler inputs).
ASSETS = [
    ("SimpleMorph/SimpleMorph.gltf", 3, 1, 1, 121),                 # 0 .. 4 s
    ("AnimatedMorphCube/AnimatedMorphCube.glb", 24, 12, 1, 126),    # 0 .. 4.199997 s
    ("AnimatedMorphSphere/AnimatedMorphSphere.glb", 1876, 960, 1, 216),  # 0 .. 7.199995 s
    ("SimpleSkin/SimpleSkin.gltf", 10, 8, 1, 166),                  # 0 .. 5.5 s
    ("RiggedSimple/RiggedSimple.glb", 160, 188, 1, 62),             # 0.041667 .. 2.083333 s
    ("CesiumMan/CesiumMan.glb", 3273, 4672, 1, 59),                 # 0.041667 .. 2 s
    ("BoxAnimated/BoxAnimated.glb", 320, 254, 2, 112),              # 0 .. 3.70833 s
    ("InterpolationTest/InterpolationTest.glb", 220, 110, 10, 49),  # 0.041667 .. 1.666667 s
    ("MorphPrimitivesTest/MorphPrimitivesTest.glb", 30, 32, 2, 1),  # no animation
]


@pytest.mark.parametrize("relative,n_vertices,n_faces,n_sub,n_frames", ASSETS)
def test_shared_assets_load(relative, n_vertices, n_faces, n_sub, n_frames):
    seq = gltf.load(shared_path("gltf/" + relative))
    assert (seq.n_vertices, seq.n_faces, len(seq.submeshes), seq.n_frames) == (
        n_vertices, n_faces, n_sub, n_frames)
    assert sum(s.vertex_count for s in seq.submeshes) == n_vertices
    assert sum(s.face_count for s in seq.submeshes) == n_faces
    assert np.isfinite(seq.positions).all()
    if n_frames > 1:
        assert np.ptp(seq.positions, axis=0).max() > 0  # something moves


@pytest.mark.parametrize("relative", ["AnimatedMorphCube/AnimatedMorphCube.glb", "BoxAnimated/BoxAnimated.glb",
                                      "InterpolationTest/InterpolationTest.glb", "SimpleMorph/SimpleMorph.gltf"])
def test_frame_zero_at_rest_matches_trimesh_world_space(relative):
    """Assets whose first animation frame is the rest pose: compare with trimesh's
    independent scene-graph evaluation, per node in order where names are unique,
    else as sorted vertex sets."""
    trimesh = pytest.importorskip("trimesh")
    path = shared_path("gltf/" + relative)
    seq = gltf.load(path)
    scene = trimesh.load(path, process=False)
    ours = seq.positions[0].astype(np.float64)
    names = [s.name for s in seq.submeshes]
    if all(names) and len(set(names)) == len(names) and set(names) <= set(scene.graph.nodes_geometry):
        for sub in seq.submeshes:
            transform, geometry = scene.graph[sub.name]
            theirs = trimesh.transformations.transform_points(scene.geometry[geometry].vertices, transform)
            np.testing.assert_allclose(ours[sub.vertex_start:sub.vertex_start + sub.vertex_count], theirs,
                                       atol=1e-5)
    else:
        theirs = np.concatenate([m.vertices for m in scene.dump()])
        assert theirs.shape == ours.shape
        a = ours[np.lexsort(np.round(ours, 5).T[::-1])]
        b = theirs[np.lexsort(np.round(theirs, 5).T[::-1])]
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_cesium_man_round_trip_within_half_a_step():
    seq = gltf.load(shared_path("gltf/CesiumMan/CesiumMan.glb"))
    assert seq.times is not None and seq.times[0] == pytest.approx(1 / 24, abs=1e-6)
    data = ms.encode(seq)
    back = ms.decode(data)
    step = ms.inspect(data)["step"]
    assert back.positions.shape == seq.positions.shape
    # the codec may reorder faces and rotate their corners (not their orientation)
    assert canonical_faces(back.faces) == canonical_faces(seq.faces)
    error = np.abs(back.positions.astype(np.float64) - seq.positions.astype(np.float64))
    ulp = np.spacing(np.abs(seq.positions)).astype(np.float64)
    assert np.all(error <= step / 2 + ulp)
