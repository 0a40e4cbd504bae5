"""glTF export: the layout worked out by hand on tiny sequences, read back by our
importer and by pygltflib, checked by the Khronos validator, and played by three.js
(the reference client); three.js also cross-checks our import of the Khronos samples."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pygltflib
import pytest

import meshseq_converters
import meshseq_format as ms
from meshseq_converters import gltf
from meshseq_format.errors import InvalidOptionsError, InvalidSequenceError
from meshseq_format.model import MeshSequence, SubMesh
from tests.conftest import PROJECT_ROOT, node_package, shared_path

JS = PROJECT_ROOT / "tests" / "js"


def run_node(script: str, package: str, args=(), request=None):
    """Run ``tests/js/<script>`` (needs npm ``package``) and parse its JSON output."""
    node_package(package)
    proc = subprocess.run(["node", str(JS / script), *map(str, args)], cwd=PROJECT_ROOT, capture_output=True,
                          text=True, input=None if request is None else json.dumps(request), timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def validate(paths) -> list[dict]:
    return run_node("validate.mjs", "gltf-validator", paths)


def three_positions(requests) -> list[tuple[np.ndarray, list[int]]]:
    """Per request, three.js's world positions (times, V, 3) of all meshes in scene order,
    and the vertex count of each mesh."""
    out = []
    for result in run_node("three_positions.mjs", "three", request=requests):
        meshes = result["meshes"]
        n_times = len(meshes[0]["positions"])
        out.append((np.concatenate([np.asarray(m["positions"]).reshape(n_times, -1, 3) for m in meshes], axis=1),
                    [m["count"] for m in meshes]))
    return out


def view_array(document: dict, binary: bytes, view_index: int, ctype: int, count: int) -> np.ndarray:
    view = document["bufferViews"][view_index]
    dtype = {5126: "<f4", 5121: "<u1", 5123: "<u2", 5125: "<u4"}[ctype]
    return np.frombuffer(binary, dtype=dtype, count=count, offset=view["byteOffset"])


def document_array(document: dict, binary: bytes, index: int) -> np.ndarray:
    """Accessor ``index`` read straight from the buffer (tightly packed, as exported),
    a sparse one (zeros plus the listed values; SCALAR only) expanded."""
    acc = document["accessors"][index]
    width = {"SCALAR": 1, "VEC3": 3}[acc["type"]]
    if "sparse" in acc:
        sparse = acc["sparse"]
        data = np.zeros(acc["count"], dtype="<f4")
        indices = view_array(document, binary, sparse["indices"]["bufferView"], sparse["indices"]["componentType"],
                             sparse["count"])
        data[indices] = view_array(document, binary, sparse["values"]["bufferView"], acc["componentType"],
                                   sparse["count"])
        return data
    data = view_array(document, binary, acc["bufferView"], acc["componentType"], acc["count"] * width)
    return data.reshape(acc["count"], width) if width > 1 else data


def accessor_array(exported: gltf.GltfExport, index: int) -> np.ndarray:
    return document_array(exported.document, exported.binary, index)


def playback_bound(seq: MeshSequence, exported: gltf.GltfExport) -> np.ndarray:
    """How far a player may be from frame t at the frame's own time: two float32 steps
    of the largest magnitude involved (frame 0 plus one or two float32 deltas, each
    rounded once), and with LINEAR the blend towards the next frame that the key time,
    rounded down to float32, leaves: (t - key) / (next key - key) of the motion."""
    p = seq.positions.astype(np.float64)
    refs = np.asarray(exported.references)
    bound = 2 * np.spacing((np.abs(p) + np.abs(p[refs]) + np.abs(p[:1])).astype(np.float32)).astype(np.float64)
    if seq.n_frames > 1:
        sampler = exported.document["animations"][0]["samplers"][0]
        if sampler["interpolation"] == "LINEAR":
            keys = accessor_array(exported, sampler["input"]).astype(np.float64)
            lag = (seq.frame_times() - keys[:seq.n_frames])[:-1] / np.diff(keys)[:seq.n_frames - 1]
            bound[:-1] += lag[:, None, None] * np.abs(np.diff(p, axis=0))
    return bound


def assert_plays(played: np.ndarray, seq: MeshSequence, exported: gltf.GltfExport) -> None:
    excess = np.abs(played - seq.positions.astype(np.float64)) - playback_bound(seq, exported)
    assert excess.max() <= 0, f"off by up to {excess.max():.3g} more than float32 rounding allows"


def two_nodes(n_frames: int = 3, fps: float = 4.0, times=None) -> MeshSequence:
    """Node "a" (mesh "m": a triangle and a quad as two primitives) and node "b" (mesh
    "n": one triangle); frame t is the base with vertex v moved by (t, v, -t) / 4."""
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],                # a/m primitive 0
                     [2, 0, 0], [3, 0, 0], [3, 1, 0], [2, 1, 0],     # a/m primitive 1
                     [0, 0, 2], [1, 0, 2], [0, 1, 2]], dtype=np.float32)  # b/n primitive 0
    t = np.arange(n_frames)[:, None, None] * np.array([1, 0, -1])
    v = np.arange(len(base))[None, :, None] * np.array([0, 1, 0])
    positions = base[None] + (t + v) / 4.0
    faces = np.array([[0, 1, 2], [3, 4, 5], [3, 5, 6], [7, 8, 9]])
    subs = (SubMesh("a", 0, 3, 0, 1, "m", 0), SubMesh("a", 3, 4, 1, 2, "m", 1), SubMesh("b", 7, 3, 3, 1, "n", 0))
    return MeshSequence(positions, faces, fps=fps, times=times, name="two", submeshes=subs)


def with_points() -> MeshSequence:
    """A triangle, an empty sub-mesh and two loose vertices."""
    positions = np.arange(2 * 5 * 3, dtype=np.float32).reshape(2, 5, 3)
    subs = (SubMesh("tri", 0, 3, 0, 1), SubMesh("empty", 3, 0, 1, 0), SubMesh("points", 3, 2, 1, 0))
    return MeshSequence(positions, [[0, 1, 2]], submeshes=subs)


def random_sequence(n_frames: int, n_vertices: int, seed: int, **fields) -> MeshSequence:
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(1, n_vertices, 3)) * 3 + np.cumsum(rng.normal(size=(n_frames, n_vertices, 3)), 0)
    faces = np.stack([np.arange(n_vertices - 2), np.arange(1, n_vertices - 1), np.arange(2, n_vertices)], axis=1)
    return MeshSequence(positions, faces, **fields)


# --------------------------------------------------------------------------- layout by hand


def test_layout_by_hand():
    seq = two_nodes()
    exported = gltf.build(seq)
    doc = exported.document
    assert [n.get("name") for n in doc["nodes"]] == ["a", "b"]
    assert [m.get("name") for m in doc["meshes"]] == ["m", "n"]
    assert [len(m["primitives"]) for m in doc["meshes"]] == [2, 1]
    assert doc["scenes"] == [{"nodes": [0, 1], "name": "two"}]
    prims = [p for m in doc["meshes"] for p in m["primitives"]]
    # indices are local to each primitive
    assert [accessor_array(exported, p["indices"]).tolist() for p in prims] == [
        [0, 1, 2], [0, 1, 2, 0, 2, 3], [0, 1, 2]]
    assert {doc["accessors"][p["indices"]]["componentType"] for p in prims} == {5123}
    # POSITION is frame 0; target t-1 is frame t minus frame 0: (t, 0, -t) / 4 for every vertex
    assert accessor_array(exported, prims[1]["attributes"]["POSITION"]).tolist() == [
        [2, 0.75, 0], [3, 1, 0], [3, 2.25, 0], [2, 2.5, 0]]
    for p in prims:
        targets = [accessor_array(exported, t["POSITION"]) for t in p["targets"]]
        assert len(targets) == 2
        for t, delta in enumerate(targets, start=1):
            assert np.all(delta == [t / 4, 0, -t / 4])
            acc = doc["accessors"][p["targets"][t - 1]["POSITION"]]
            assert acc["min"] == acc["max"] == [t / 4, 0, -t / 4]
    assert exported.frame_accessors == (
        tuple(p["attributes"]["POSITION"] for p in prims),
        tuple(p["targets"][0]["POSITION"] for p in prims),
        tuple(p["targets"][1]["POSITION"] for p in prims))
    # one STEP weights channel per node, keyed at t / fps = 0, 0.25, 0.5 (exact in float32)
    (anim,) = doc["animations"]
    assert [c["target"] for c in anim["channels"]] == [{"node": 0, "path": "weights"}, {"node": 1, "path": "weights"}]
    sampler = anim["samplers"][0]
    assert sampler["interpolation"] == "STEP"
    assert accessor_array(exported, sampler["input"]).tolist() == [0, 0.25, 0.5]
    assert accessor_array(exported, sampler["output"]).tolist() == [0, 0, 1, 0, 0, 1]


def test_keyframe_interval_weights_by_hand():
    seq = two_nodes(n_frames=5)
    exported = gltf.build(seq, gltf.ExportOptions(interpolation="LINEAR", keyframe_interval=2))
    assert exported.references == (0, 0, 0, 2, 0)
    sampler = exported.document["animations"][0]["samplers"][0]
    assert sampler["interpolation"] == "LINEAR"
    # frame 3 = frame 0 + (frame 2 - frame 0) + (frame 3 - frame 2): weights 1 on targets 1 and 2
    assert accessor_array(exported, sampler["output"]).reshape(5, 4).tolist() == [
        [0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 1, 1, 0], [0, 0, 0, 1]]
    delta3 = accessor_array(exported, exported.frame_accessors[3][0])
    assert np.all(delta3 == [0.25, 0, -0.25])  # frame 3 minus frame 2


def test_key_times_round_down_with_a_closing_key():
    """127 frames at 30 fps: 126/30 = 4.2 is no float32, so its key is the float32 just
    below, and a closing key just above repeats the last frame."""
    seq = random_sequence(127, 4, seed=1)
    exported = gltf.build(seq)
    sampler = exported.document["animations"][0]["samplers"][0]
    keys = accessor_array(exported, sampler["input"]).astype(np.float64)
    times = np.arange(127) / 30
    assert len(keys) == 128
    assert np.all(keys[:127] <= times) and np.all(keys[:127] > times - np.spacing(np.float32(times)))
    assert keys[126] == np.float32(4.2) and float(np.float32(4.2)) < 4.2
    assert keys[127] == np.nextafter(np.float32(4.2), np.float32(5)) and keys[127] > 4.2
    weights = accessor_array(exported, sampler["output"]).reshape(128, 126)
    assert np.array_equal(weights[127], weights[126]) and weights[126, 125] == 1
    acc = exported.document["accessors"][sampler["input"]]
    assert (acc["min"], acc["max"]) == ([0.0], [float(keys[127])])


def test_faceless_sub_meshes_become_points_and_empty_ones_are_left_out():
    exported = gltf.build(with_points())
    assert [n["name"] for n in exported.document["nodes"]] == ["tri", "points"]
    tri, points = (m["primitives"][0] for m in exported.document["meshes"])
    assert "mode" not in tri and "indices" in tri
    assert points["mode"] == 0 and "indices" not in points
    assert accessor_array(exported, points["attributes"]["POSITION"]).tolist() == [[9, 10, 11], [12, 13, 14]]
    assert np.all(accessor_array(exported, points["targets"][0]["POSITION"]) == 15)


def test_faceless_sub_meshes_survive_the_codec():
    """The codec stores a faceless sub-mesh's face range as (0, 0) wherever it stood;
    the exporter must accept an empty range at any start."""
    seq = with_points()
    decoded = ms.decode(ms.encode(seq))
    exported = gltf.build(decoded)
    assert [n["name"] for n in exported.document["nodes"]] == ["tri", "points"]


def test_uint32_indices_beyond_65535_vertices():
    n = 70_000
    positions = np.zeros((1, n, 3), np.float32)
    positions[0, :, 0] = np.arange(n)
    seq = MeshSequence(positions, [[0, n - 2, n - 1]])
    exported = gltf.build(seq)
    (prim,) = exported.document["meshes"][0]["primitives"]
    assert exported.document["accessors"][prim["indices"]]["componentType"] == 5125
    assert accessor_array(exported, prim["indices"]).tolist() == [0, n - 2, n - 1]
    assert "animations" not in exported.document and "targets" not in prim


# --------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix,interpolation,keyframe_interval", [
    (".glb", "STEP", 0), (".gltf", "LINEAR", 0), (".glb", "LINEAR", 4), (".gltf", "STEP", 3)])
def test_our_importer_reads_the_export_back(tmp_path, suffix, interpolation, keyframe_interval):
    seq = random_sequence(11, 40, seed=2)
    late = two_nodes(n_frames=9, fps=24, times=np.float32(1 / 24) + np.arange(9) / 24)
    options = gltf.ExportOptions(interpolation, keyframe_interval)
    for s in (seq, late):
        path = tmp_path / f"{s.name or 'seq'}{suffix}"
        if options == gltf.ExportOptions():
            meshseq_converters.save(s, path)  # dispatch by suffix
        else:
            gltf.save(s, path, options=options)
        back = gltf.load(path, fps=s.fps)
        assert back.n_frames == s.n_frames and np.array_equal(back.faces, s.faces)
        assert_plays(back.positions, s, gltf.build(s, options))
        expected_subs = s.submeshes or (SubMesh("", 0, s.n_vertices, 0, s.n_faces),)
        assert back.submeshes == expected_subs
        if s.times is not None:
            np.testing.assert_allclose(back.times, s.times, rtol=0, atol=1e-9)


def test_pygltflib_reads_the_same_layout(tmp_path):
    path = tmp_path / "two.glb"
    gltf.save(two_nodes(), path)
    doc = pygltflib.GLTF2.load(str(path))
    assert [n.name for n in doc.nodes] == ["a", "b"]
    assert [(m.name, len(m.primitives), [len(p.targets) for p in m.primitives]) for m in doc.meshes] == [
        ("m", 2, [2, 2]), ("n", 1, [2])]
    assert [doc.accessors[p.attributes.POSITION].count for m in doc.meshes for p in m.primitives] == [3, 4, 3]


def test_progress_and_atomic_replacement(tmp_path, monkeypatch):
    path = tmp_path / "out.glb"
    calls = []
    gltf.save(two_nodes(), path, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    gltf.save(two_nodes(4), path)  # an existing file is replaced, as for .npz
    assert gltf.load(path, fps=4).n_frames == 4
    before = path.read_bytes()
    crossing = MeshSequence(np.zeros((2, 4, 3)), [[0, 1, 3]],
                            submeshes=(SubMesh("x", 0, 3, 0, 1), SubMesh("y", 3, 1, 1, 0)))
    with pytest.raises(InvalidSequenceError, match="a face uses a vertex of another sub-mesh"):
        meshseq_converters.save(crossing, path)
    # a failure while the file is written leaves the old one and no temporary file
    monkeypatch.setattr(gltf, "glb_bytes", lambda document, binary: "not bytes")
    with pytest.raises(TypeError):
        gltf.save(two_nodes(), path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["out.glb"]


def test_bad_options_and_sequences_raise_meshseq_errors():
    with pytest.raises(InvalidOptionsError, match="interpolation"):
        gltf.ExportOptions(interpolation="CUBICSPLINE")
    with pytest.raises(InvalidOptionsError, match="keyframe_interval"):
        gltf.ExportOptions(keyframe_interval=-1)
    partial = MeshSequence(np.zeros((1, 4, 3)), [[0, 1, 2]], submeshes=(SubMesh("x", 0, 3, 0, 1),))
    with pytest.raises(InvalidSequenceError, match="cover 3 of 4 vertices"):
        gltf.build(partial)
    gap = MeshSequence(np.zeros((1, 4, 3)), [[1, 2, 3]], submeshes=(SubMesh("x", 1, 3, 0, 1),))
    with pytest.raises(InvalidSequenceError, match="tile the vertices and faces"):
        gltf.build(gap)
    early = MeshSequence(np.zeros((2, 3, 3)), [[0, 1, 2]], times=[-1.0, 0.0])
    with pytest.raises(InvalidSequenceError, match="start at 0 or later"):
        gltf.build(early)
    close = MeshSequence(np.zeros((2, 3, 3)), [[0, 1, 2]], times=[1.0, 1.0 + 1e-9])
    with pytest.raises(InvalidSequenceError, match="same float32"):
        gltf.build(close)


# --------------------------------------------------------------------------- third-party checks

SAMPLES = "gltf/{0}/{0}.{1}"


def write_exports(folder, cases: dict) -> dict:
    """name -> (sequence, build result, path) for each ``name: (sequence, options)``."""
    out = {}
    for name, (seq, options) in cases.items():
        path = folder / name
        gltf.save(seq, path, options=options)
        out[name] = (seq, gltf.build(seq, options), path)
    return out


@pytest.fixture(scope="module")
def synthetic_exports(tmp_path_factory):
    """Sub-meshes, both interpolations, key frames, a late start, a closing key, 32-bit
    indices, a single frame and a POINTS primitive."""
    big = np.zeros((1, 70_000, 3), np.float32)
    big[0, :, 0] = np.arange(70_000)
    return write_exports(tmp_path_factory.mktemp("synthetic"), {
        "two_step.glb": (two_nodes(5), gltf.ExportOptions()),
        "two_linear.gltf": (two_nodes(5), gltf.ExportOptions("LINEAR")),
        "two_keyframes.glb": (two_nodes(7), gltf.ExportOptions("LINEAR", 3)),
        "late_start.gltf": (two_nodes(9, fps=24, times=np.float32(1 / 24) + np.arange(9) / 24), gltf.ExportOptions()),
        "closing_key.glb": (random_sequence(127, 30, seed=3), gltf.ExportOptions("LINEAR")),
        "uint32.glb": (MeshSequence(big, [[0, 69_998, 69_999]]), gltf.ExportOptions()),
        "one_frame.gltf": (random_sequence(1, 5, seed=4), gltf.ExportOptions()),
        "points.glb": (with_points(), gltf.ExportOptions()),
    })


@pytest.fixture(scope="module")
def sample_exports(tmp_path_factory):
    """Two Khronos samples re-exported: two nodes (STEP, .glb); ten single-primitive
    nodes and three samplers (LINEAR with key frames, .gltf)."""
    return write_exports(tmp_path_factory.mktemp("samples"), {
        "BoxAnimated.glb": (gltf.load(shared_path(SAMPLES.format("BoxAnimated", "glb"))), gltf.ExportOptions()),
        "InterpolationTest.gltf": (gltf.load(shared_path(SAMPLES.format("InterpolationTest", "glb"))),
                                   gltf.ExportOptions("LINEAR", 8)),
    })


def test_khronos_validator_detects_a_wrong_morph_target_max(synthetic_exports, tmp_path):
    """A negative control: the validator really checks morph-target bounds."""
    _, exported, _ = synthetic_exports["two_step.glb"]
    document = json.loads(json.dumps(exported.document))
    document["accessors"][exported.frame_accessors[2][1]]["max"][0] += 1
    broken = tmp_path / "broken.glb"
    broken.write_bytes(gltf.glb_bytes(document, exported.binary))
    (report,) = validate([broken])
    assert [m["code"] for m in report["messages"]] == ["ACCESSOR_MAX_MISMATCH"]


@pytest.mark.parametrize("which", ["synthetic_exports", "sample_exports"])
def test_khronos_validator_finds_no_errors(request, which):
    exports = request.getfixturevalue(which)
    for report in validate([path for _, _, path in exports.values()]):
        assert (report["numErrors"], report["numWarnings"]) == (0, 0), (report["file"], report["messages"])


@pytest.mark.parametrize("which", ["synthetic_exports", "sample_exports"])
def test_three_js_plays_the_export_frame_by_frame(request, which):
    exports = request.getfixturevalue(which)
    # three.js's Mesh.getVertexPosition covers triangles only; the 70,000-vertex file is slow in JSON
    names = [n for n, (seq, _, _) in exports.items() if seq.n_vertices < 10_000 and n != "points.glb"]
    requests = [{"file": str(exports[n][2]), "times": exports[n][0].frame_times().tolist()} for n in names]
    # between frames: STEP holds frame i, LINEAR is halfway between frames i and i + 1
    halfway = {"two_step.glb": "STEP", "two_linear.gltf": "LINEAR"} if which == "synthetic_exports" else {}
    requests += [{"file": str(exports[n][2]), "times": (exports[n][0].frame_times()[:-1] + 0.125).tolist()}
                 for n in halfway]
    played = three_positions(requests)
    for name, (positions, counts) in zip(names, played):
        seq, exported, _ = exports[name]
        assert counts == [s.vertex_count for s in seq.submeshes] or counts == [seq.n_vertices]
        assert_plays(positions, seq, exported)
    for (name, interpolation), (positions, _) in zip(halfway.items(), played[len(names):]):
        frames = exports[name][0].positions.astype(np.float64)
        expected = frames[:-1] if interpolation == "STEP" else (frames[:-1] + frames[1:]) / 2
        np.testing.assert_allclose(positions, expected, rtol=0, atol=1e-6)


# Morph and skinned samples; BoxAnimated and InterpolationTest move whole nodes
# (InterpolationTest with all three samplers).  MorphPrimitivesTest has no animation
# (static morph weights, one frame); every other sample moves.
CROSS_CHECK = ["SimpleMorph.gltf", "AnimatedMorphCube.glb", "AnimatedMorphSphere.glb", "MorphPrimitivesTest.glb",
               "SimpleSkin.gltf", "RiggedSimple.glb", "CesiumMan.glb", "RecursiveSkeletons.glb", "BoxAnimated.glb",
               "InterpolationTest.glb"]
# Where three.js evaluates differently by design.  SimpleSkin's rotation keys have norms
# 0.99985 .. 1.00023: we normalise them as the spec says, three.js slerps them as stored.
DIFFERS_BY_DESIGN = {"SimpleSkin.gltf"}


@pytest.fixture(scope="module")
def cross_check():
    """name -> (our sequence, frame indices, three.js positions there, mesh vertex counts)."""
    ours, requests = {}, []
    for name in CROSS_CHECK:
        stem, suffix = name.split(".")
        path = shared_path(SAMPLES.format(stem, suffix))
        seq = gltf.load(path)
        frames = np.unique(np.linspace(0, seq.n_frames - 1, 7).round().astype(int))
        ours[name] = (seq, frames)
        requests.append({"file": str(path), "times": seq.frame_times()[frames].tolist()})
    return {name: ours[name] + played for name, played in zip(CROSS_CHECK, three_positions(requests))}


@pytest.mark.parametrize("name", CROSS_CHECK)
def test_import_agrees_with_three_js(cross_check, name):
    seq, frames, theirs, counts = cross_check[name]
    assert counts == [s.vertex_count for s in seq.submeshes]
    points = seq.positions.reshape(-1, 3)
    diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    error = np.abs(theirs - seq.positions[frames]).max() / diagonal
    assert error <= 5e-4
    if name not in DIFFERS_BY_DESIGN:
        assert error <= 1e-6  # float32 agreement
    assert (seq.n_frames > 1 and np.ptp(seq.positions, axis=0).max() > 0) == (name != "MorphPrimitivesTest.glb")


@pytest.mark.parametrize("name", ["BoxAnimated.glb", "InterpolationTest.glb", "RiggedSimple.glb",
                                  "MorphPrimitivesTest.glb"])  # the last: one mesh of two primitives
def test_gltf_msq_gltf_keeps_the_sub_mesh_split(tmp_path, name):
    stem, suffix = name.split(".")
    source = gltf.load(shared_path(SAMPLES.format(stem, suffix)))
    data = ms.encode(source)
    step = ms.inspect(data)["step"]
    decoded = ms.decode(data)
    path = tmp_path / name
    gltf.save(decoded, path)
    (report,) = validate([path])
    assert report["numErrors"] == 0, report["messages"]
    doc = pygltflib.GLTF2.load(str(path))
    written = [(doc.nodes[i].name or "", doc.meshes[doc.nodes[i].mesh].name or "", p,
                doc.accessors[prim.attributes.POSITION].count)
               for i in doc.scenes[0].nodes for p, prim in enumerate(doc.meshes[doc.nodes[i].mesh].primitives)]
    assert written == [(s.name, s.mesh_name, s.primitive, s.vertex_count) for s in source.submeshes]
    back = gltf.load(path, fps=source.fps)
    assert back.submeshes == source.submeshes and back.n_frames == source.n_frames
    error = np.abs(back.positions.astype(np.float64) - source.positions)
    assert error.max() <= step / 2 + 4 * np.spacing(np.abs(source.positions).max())


def test_command_line_decodes_to_glb(tmp_path, capsys):
    from meshseq import cli

    seq = two_nodes(6)
    stream = tmp_path / "two.msq"
    ms.write(stream, seq)
    assert cli.main(["decode", str(stream), "-o", str(tmp_path / "two.glb")]) == 0
    back = gltf.load(tmp_path / "two.glb", fps=seq.fps)
    assert back.submeshes == seq.submeshes and back.n_frames == 6
    step = ms.inspect(stream.read_bytes())["step"]
    assert np.abs(back.positions - seq.positions).max() <= step / 2 + 1e-6
    assert cli.main(["decode", str(stream), "-o", str(tmp_path / "missing" / "two.glb")]) != 0
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("meshseq: error: ")
