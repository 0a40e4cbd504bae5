"""The MSQ_mesh_sequence_compression glTF extension (revision 2): the whole source asset
kept (materials, textures, UVs, node names, every animation), the Khronos validator on
the extension file, its fallback and the restored plain glTF, positions of the restored
file (our importer and three.js) within half a quantisation step of the source's
sampling, the JSON schemas, no per-frame JSON, the command line and malformed files."""

from __future__ import annotations

import base64
import copy
import json
from pathlib import Path

import jsonschema
import numpy as np
import pygltflib
import pytest
import referencing

import meshseq_format as ms
from meshseq.cli import main
from meshseq_converters import gltf
from meshseq_converters import gltf_extension as gx
from meshseq_format.errors import CorruptStreamError, InputFormatError
from meshseq_format.limits import Limits
from meshseq_format.model import MeshSequence, SubMesh

from .conftest import PROJECT_ROOT, shared_path
from .gltf_assets import CESIUM_CLIPS, cesium_man_clips
from .test_bad_files import pack_glb, split_glb
from .test_cli import small_sequence
from .test_converters_gltf_export import three_positions, validate

NAME = "MSQ_mesh_sequence_compression"
SCHEMAS = PROJECT_ROOT / "spec" / "extensions" / NAME / "schema"
# The shared samples whose animations deform a mesh (the others move nodes only).
DEFORMING = ["SimpleMorph/SimpleMorph.gltf", "AnimatedMorphCube/AnimatedMorphCube.glb",
             "AnimatedMorphSphere/AnimatedMorphSphere.glb", "SimpleSkin/SimpleSkin.gltf",
             "RiggedSimple/RiggedSimple.glb", "CesiumMan/CesiumMan.glb", "RecursiveSkeletons/RecursiveSkeletons.glb"]
REPLACED = ("POSITION", "NORMAL", "TANGENT")


def accessor_values(document: dict, binary: bytes, index: int) -> np.ndarray:
    """Accessor ``index`` read from a GLB's binary chunk by the glTF 2.0 rules
    (byteOffset, byteStride; no sparse), as raw components (count, width)."""
    acc = document["accessors"][index]
    dtype = np.dtype({5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
                     [acc["componentType"]])
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    view = document["bufferViews"][acc["bufferView"]]
    stride = view.get("byteStride", width * dtype.itemsize)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    rows = [np.frombuffer(binary, dtype, width, start + i * stride) for i in range(acc["count"])]
    return np.array(rows)


def image_bytes(document: dict, binary: bytes) -> list[bytes]:
    out = []
    for image in document.get("images") or []:
        view = document["bufferViews"][image["bufferView"]]
        out.append(binary[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]])
    return out


def read_source(path: Path) -> tuple[dict, bytes]:
    """A sample's JSON and buffer 0: a .glb's binary chunk, or a .gltf's base64 data URI."""
    if path.suffix == ".glb":
        return split_glb(path.read_bytes())
    document = json.loads(path.read_text())
    return document, base64.b64decode(document["buffers"][0]["uri"].partition(",")[2])


@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> Path:
    return cesium_man_clips(shared_path("gltf/CesiumMan/CesiumMan.glb"), tmp_path_factory.mktemp("clips") / "cm3.glb")


@pytest.fixture(scope="module")
def assets(clips, tmp_path_factory) -> dict[str, dict]:
    """name -> source path, the .msq.glb, its fallback and restored files (bytes)."""
    folder = tmp_path_factory.mktemp("assets")
    out = {}
    for name, path in [(n.split("/")[0], shared_path(f"gltf/{n}")) for n in DEFORMING] + [("CesiumClips", clips)]:
        files = {"ext": gx.encode_asset(path)}
        if name in WITH_FALLBACK:
            files["fallback"] = gx.encode_asset(path, fallback=True)
        files["restored"] = gltf.glb_bytes(*gx.decode(files["ext"], name))
        paths = {}
        for kind, data in files.items():
            paths[kind] = folder / f"{name}.{kind}.glb"
            paths[kind].write_bytes(data)
        out[name] = {"source": path, **files, "paths": paths}
    return out


ASSETS = [n.split("/")[0] for n in DEFORMING] + ["CesiumClips"]
WITH_FALLBACK = ("AnimatedMorphCube", "SimpleSkin", "CesiumMan", "CesiumClips")  # a morph, two skins, 3 clips


def test_the_validator_accepts_every_file(assets):
    paths = [path for a in assets.values() for path in a["paths"].values()]
    reports = {Path(r["file"]).name: r for r in validate(paths)}
    for name in assets:
        for kind in assets[name]["paths"]:
            report = reports[f"{name}.{kind}.glb"]
            assert (report["numErrors"], report["numWarnings"]) == (0, 0), (name, kind, report["messages"])
            codes = {m["code"] for m in report["messages"]}
            if kind == "restored":
                assert codes == set(), (name, report["messages"])
            else:  # the extension, and the stream's bufferView that no core object reads
                assert codes == {"UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"}, (name, report["messages"])
                unused = [m["pointer"] for m in report["messages"] if m["code"] == "UNUSED_OBJECT"]
                document, _ = split_glb(assets[name][kind])
                assert unused == [f"/bufferViews/{document['extensions'][NAME]['sequences'][0]['bufferView']}"]


@pytest.mark.parametrize("name", ASSETS)
def test_everything_the_stream_does_not_replace_is_kept(assets, name):
    source, source_bin = read_source(assets[name]["source"])
    for kind in ("ext", "restored"):
        document, binary = split_glb(assets[name][kind])
        for key in ("materials", "textures", "samplers", "cameras", "asset", "scene"):
            assert document.get(key) == source.get(key), (kind, key)
        assert [{k: v for k, v in i.items() if k != "bufferView"} for i in document.get("images", [])] == \
            [{k: v for k, v in i.items() if k != "bufferView"} for i in source.get("images", [])]
        if "images" in source and "uri" not in source["images"][0]:
            assert image_bytes(document, binary) == image_bytes(source, source_bin)
        # every node that is not a joint only (those go with their skin) keeps its name and fields
        joints = {j for skin in source.get("skins", []) for j in skin["joints"]}
        kept = [n for i, n in enumerate(source["nodes"]) if i not in joints or {"mesh", "camera"} & n.keys()]
        names = [n.get("name") for n in document["nodes"]]
        assert all(n.get("name") in names for n in kept)
        for node in kept:
            ours = document["nodes"][names.index(node.get("name"))]
            for key in ("translation", "rotation", "scale", "matrix", "camera", "extras"):
                assert ours.get(key) == node.get(key)
        # each primitive's other attributes, byte for byte, and its material
        source_prims = {(source["nodes"][i].get("name"), p): prim for i, n in enumerate(source["nodes"]) if "mesh" in n
                        for p, prim in enumerate(source["meshes"][n["mesh"]]["primitives"])}
        for node in document["nodes"]:
            for p, prim in enumerate(document["meshes"][node["mesh"]]["primitives"] if "mesh" in node else []):
                theirs = source_prims[(node.get("name"), p)]
                assert prim.get("material") == theirs.get("material")
                for attribute, index in theirs["attributes"].items():
                    if attribute in REPLACED or attribute.startswith(("JOINTS_", "WEIGHTS_")):
                        continue
                    assert np.array_equal(accessor_values(document, binary, prim["attributes"][attribute]),
                                          accessor_values(source, source_bin, index)), (kind, attribute)


@pytest.mark.parametrize("name", ["CesiumMan", "CesiumClips", "RecursiveSkeletons"])
def test_pygltflib_reads_the_restored_asset(assets, name):
    """A third-party reader: the restored plain file's materials, textures, images and
    animations are the source's, and every mesh has one morph target per frame."""
    source = pygltflib.GLTF2.load_from_bytes(Path(assets[name]["source"]).read_bytes())
    restored = pygltflib.GLTF2.load_from_bytes(assets[name]["restored"])
    for kind in ("materials", "textures", "images", "samplers"):
        assert len(getattr(restored, kind)) == len(getattr(source, kind))
    assert restored.materials == source.materials and restored.textures == source.textures
    assert sorted(str(a.name) for a in restored.animations) == sorted(str(a.name) for a in source.animations)
    frames = ms.inspect(gx.stream(assets[name]["ext"]))["frames"]
    for mesh in restored.meshes:
        assert all(len(p.targets) == frames for p in mesh.primitives)
    blob = restored.binary_blob()
    for image in restored.images:  # the texture bytes, as pygltflib finds them
        view = restored.bufferViews[image.bufferView]
        data = blob[view.byteOffset:view.byteOffset + view.byteLength]
        theirs = source.bufferViews[source.images[restored.images.index(image)].bufferView]
        assert data == source.binary_blob()[theirs.byteOffset:theirs.byteOffset + theirs.byteLength]


@pytest.mark.parametrize("name", ASSETS)
def test_every_animation_is_kept(assets, name):
    source, _ = read_source(assets[name]["source"])
    wanted = [a.get("name") for a in source["animations"]]
    document, _ = split_glb(assets[name]["ext"])
    ranges = document["extensions"][NAME]["sequences"][0]["ranges"]
    animations = document.get("animations", [])
    assert [animations[r["animation"]].get("name") if "animation" in r else r.get("name") for r in ranges] == wanted
    restored, _ = split_glb(assets[name]["restored"])
    assert sorted(map(str, (a.get("name") for a in restored["animations"]))) == sorted(map(str, wanted))


def test_the_clips_asset_has_three_ranges(assets):
    document, _ = split_glb(assets["CesiumClips"]["ext"])
    ranges = document["extensions"][NAME]["sequences"][0]["ranges"]
    assert [r["name"] for r in ranges] == list(CESIUM_CLIPS)
    # 2 s of keys at 30 fps, and half and a quarter of that
    assert [r["frames"] for r in ranges] == [59, 30, 15]
    assert "skins" not in document and "animations" not in document  # only the joints moved


@pytest.mark.parametrize("name", ASSETS)
def test_positions_within_half_a_step_of_the_source(assets, name, tmp_path):
    source_path, restored_path = assets[name]["source"], assets[name]["paths"]["restored"]
    step = ms.inspect(gx.stream(assets[name]["ext"]))["step"]
    source, _ = read_source(source_path)
    restored, _ = split_glb(assets[name]["restored"])
    restored_names = [a.get("name") for a in restored["animations"]]
    for i, animation in enumerate(source["animations"]):
        theirs = gltf.load(source_path, animation=i, space="local")
        j = restored_names.index(animation.get("name"))
        ours = gltf.load(restored_path, animation=j, space="local")
        # the same primitive instances in the same (scene) order: deformed ones now
        # morph targets, the others the source's own
        assert ours.n_frames == theirs.n_frames
        assert [s.vertex_count for s in ours.submeshes] == [s.vertex_count for s in theirs.submeshes]
        a, b = ours.positions.astype(np.float64), theirs.positions.astype(np.float64)
        slack = 4 * np.spacing(np.abs(b).max().astype(np.float32))
        assert np.abs(a - b).max() <= step / 2 + slack, animation.get("name")


@pytest.mark.parametrize("name", ["CesiumMan", "CesiumClips", "AnimatedMorphSphere", "RiggedSimple"])
def test_three_js_plays_the_restored_asset_as_the_source(assets, name):
    """three.js (skinning of the source vs morph targets of the restored file, world space)."""
    source_path = assets[name]["source"]
    step = ms.inspect(gx.stream(assets[name]["ext"]))["step"]
    source, _ = read_source(source_path)
    requests, expected = [], []
    for i, animation in enumerate(source["animations"]):
        seq = gltf.load(source_path, animation=i)
        local = gltf.load(source_path, animation=i, space="local")
        frames = np.unique(np.linspace(0, seq.n_frames - 1, 5).round().astype(int))
        times = seq.frame_times()[frames].tolist()
        requests.append({"file": str(assets[name]["paths"]["restored"]), "times": times,
                         "animation": animation.get("name", i) if animation.get("name") else i})
        scale = np.ptp(seq.positions[0], axis=0).max() / np.ptp(local.positions[0], axis=0).max()
        expected.append((seq.positions[frames].astype(np.float64), scale))
    for (played, _), (frames, scale) in zip(three_positions(requests), expected):
        assert played.shape == frames.shape
        assert np.abs(played - frames).max() <= (step / 2 * np.sqrt(3) + 1e-6) * scale * 1.01


def test_no_per_frame_json():
    """The document is the same size however many frames the stream holds."""
    sizes = {len(json.dumps(split_glb(gx.encode(small_sequence(frames)))[0])) for frames in (6, 60, 600)}
    assert max(sizes) - min(sizes) <= 8  # the digits of counts, min/max and the frame count


def test_fallback_is_the_restored_file_plus_the_stream(assets):
    for name in ("CesiumMan", "CesiumClips"):
        fallback = assets[name]["fallback"]
        document, _ = split_glb(fallback)
        assert NAME in document["extensionsUsed"] and NAME not in document.get("extensionsRequired", [])
        assert gltf.glb_bytes(*gx.decode(fallback, name)) == assets[name]["restored"]
        # read as plain glTF (our importer ignores the extension it does not need)
        plain = gltf.load(assets[name]["paths"]["fallback"], space="local")
        restored = gltf.load(assets[name]["paths"]["restored"], space="local")
        assert np.array_equal(plain.positions, restored.positions)


@pytest.mark.parametrize("which", ["small", "points_and_empty"])
def test_a_bare_sequence_restores_to_its_decoded_frames(which, tmp_path):
    seq = small_sequence() if which == "small" else points_and_empty()
    data = gx.encode(seq, interpolation="STEP")
    decoded = ms.decode(ms.encode(seq))
    assert np.array_equal(gx.sequence(data).positions, decoded.positions)
    (tmp_path / "plain.glb").write_bytes(gltf.glb_bytes(*gx.decode(data)))
    document, _ = split_glb((tmp_path / "plain.glb").read_bytes())
    assert document["animations"][0]["name"] == (seq.name or "frames")
    modes = [p.get("mode", 4) for m in document["meshes"] for p in m["primitives"]]
    assert modes == ([4] if which == "small" else [0, 4])
    if which == "small":
        played = gltf.load(tmp_path / "plain.glb", fps=seq.fps)
    else:
        with pytest.warns(UserWarning, match="has mode 0, not triangles; skipped"):
            played = gltf.load(tmp_path / "plain.glb", fps=seq.fps)
    triangles = [s for s in decoded.submeshes if s.face_count] or [SubMesh("", 0, decoded.n_vertices, 0, 0)]
    part = slice(triangles[0].vertex_start, triangles[0].vertex_start + triangles[0].vertex_count)
    frames = decoded.positions[:, part]
    # frame 0 plus a float32 delta: equal up to that sum's float32 rounding
    assert np.all(np.abs(played.positions - frames) <= np.spacing(np.abs(frames) + np.abs(frames[:1])))


def points_and_empty() -> MeshSequence:
    """Sub-meshes the exporter treats specially: one without faces (a POINTS primitive)
    and one without vertices (no primitive at all), before a quad."""
    base = np.array([[3, 0, 0], [3, 1, 0], [4, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    positions = np.stack([base + [0, 0, 0.1 * t] * base[:, :1] for t in range(4)])
    subs = (SubMesh("pts", 0, 3, 0, 0, "p"), SubMesh("empty", 3, 0, 0, 0, "e"), SubMesh("quad", 3, 4, 0, 2, "q"))
    return MeshSequence(positions, [[3, 4, 5], [3, 5, 6]], submeshes=subs)


def test_the_extension_objects_follow_the_schemas(assets):
    base = {"glTFid.schema.json": {"type": "integer", "minimum": 0},  # stand-ins for the
            "glTFProperty.schema.json": {"type": "object"}}          # core glTF schemas
    schemas = {path.name: json.loads(path.read_text()) for path in SCHEMAS.glob("*.json")}
    registry = referencing.Registry().with_resources(
        (uri, referencing.Resource.from_contents(s, default_specification=referencing.jsonschema.DRAFT202012))
        for uri, s in {**base, **schemas}.items())
    root = jsonschema.Draft202012Validator(schemas[f"glTF.{NAME}.schema.json"], registry=registry)
    primitive = jsonschema.Draft202012Validator(schemas[f"mesh.primitive.{NAME}.schema.json"], registry=registry)
    for name in ("CesiumClips", "SimpleMorph"):
        document, _ = split_glb(assets[name]["ext"])
        root.validate(document["extensions"][NAME])
        for mesh in document["meshes"]:
            for p in mesh["primitives"]:
                primitive.validate(p["extensions"][NAME])
                assert "targets" not in p and "bufferView" not in document["accessors"][p["attributes"]["POSITION"]]
    for bad in ({"sequences": []}, {"sequences": [{"bufferView": 0}]},
                {"sequences": [{"bufferView": 0, "ranges": [{"frames": 0}]}]},
                {"sequences": [{"bufferView": 0, "ranges": [{"frames": 2}], "interpolation": "CUBICSPLINE"}]}):
        with pytest.raises(jsonschema.ValidationError):
            root.validate(bad)
    with pytest.raises(jsonschema.ValidationError):
        primitive.validate({"submesh": 0})


def test_key_times_by_hand():
    # 0.2 lies between the float32s 0.199999988079 and 0.200000002980: the key is the one
    # below, the closing key the one above; 0.5 is a float32, so no closing key
    below, above = np.float32(0.19999998807907104), np.float32(0.20000000298023224)
    assert np.nextafter(below, np.float32(1)) == above
    assert gltf.key_times(np.array([0.0, 0.1, 0.2])).tolist() == [0.0, np.float32(0.099999994), below, above]
    assert gltf.key_times(np.array([0.0, 0.5])).tolist() == [0.0, 0.5]


def test_vertex_normals_by_hand():
    # two triangles folded along the x axis: areas 1/2 and 1, normals +z and -y;
    # vertex 4 is on no triangle
    frame = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 2], [5, 5, 5]], np.float32)
    faces = np.array([[0, 1, 2], [0, 3, 1]])
    normals = gx.vertex_normals(frame[None], faces)[0]
    # cross((1,0,0),(0,1,0)) = (0,0,1); cross((0,0,2),(1,0,0)) = (0,2,0)
    shared = np.array([0, 2, 1]) / np.sqrt(5)
    np.testing.assert_allclose(normals, [shared, shared, [0, 0, 1], [0, 1, 0], [0, 0, 1]], rtol=0, atol=1e-7)


def test_cli_encode_decode_and_read(tmp_path, capsys, clips):
    out = tmp_path / "cm.msq.glb"
    assert main(["encode", str(clips), "-o", str(out), "--bits", "11"]) == 0
    assert out.read_bytes() == gx.encode_asset(clips, ms.EncodeOptions(bits=11))
    assert main(["encode", str(clips), "-o", str(tmp_path / "cm.glb"), "--bits", "11"]) == 0
    assert (tmp_path / "cm.glb").read_bytes() == out.read_bytes()  # .glb too: the extension, not a raw stream
    assert main(["encode", str(clips), "-o", str(tmp_path / "cm.msq"), "--bits", "11"]) == 0
    assert (tmp_path / "cm.msq").read_bytes()[:8] == b"\x89MSQ\r\n\x1a\n"
    assert main(["decode", str(out), "-o", str(tmp_path / "plain.glb")]) == 0
    assert (tmp_path / "plain.glb").read_bytes() == gltf.glb_bytes(*gx.decode(out.read_bytes()))
    assert main(["decode", str(out), "-o", str(tmp_path / "frames.npz")]) == 0
    capsys.readouterr()
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["bits"] == 11 and NAME in info["container"] and info["frames"] == 59 + 30 + 15
    box = shared_path("gltf/BoxAnimated/BoxAnimated.glb")
    assert main(["encode", str(box), "-o", str(tmp_path / "box.glb")]) == 1
    assert main(["encode", str(clips), "-o", str(tmp_path / "x.glb"), "--animation", "Walk"]) == 2
    assert main(["encode", str(clips), "-o", str(tmp_path / "x.msq"), "--gltf-fallback"]) == 2
    assert main(["encode", str(clips), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"meshseq: error: {box}: its animations deform no mesh (no skin, no animated morph weights): "
                   f"nothing for {NAME} to carry; they move nodes only",
                   "meshseq: error: --animation: a .glb output carries every animation of the whole scene, "
                   "in each mesh node's own space",
                   "meshseq: error: --gltf-fallback applies to a .glb output only",
                   f"meshseq: error: {tmp_path / 'x.npz'}: encode writes a .msq stream, or a .msq.glb / .glb "
                   f"carrying one under {NAME}"]
    assert not (tmp_path / "box.glb").exists() and not (tmp_path / "x.glb").exists()


def _corrupt_stream(document: dict, binary: bytearray) -> None:
    view = document["bufferViews"][document["extensions"][NAME]["sequences"][0]["bufferView"]]
    binary[view["byteOffset"] + view["byteLength"] // 2] ^= 0xFF


def _primitive_ext(document: dict) -> dict:
    return document["meshes"][0]["primitives"][0]["extensions"][NAME]


def _ranges(document: dict) -> list:
    return document["extensions"][NAME]["sequences"][0]["ranges"]


@pytest.mark.parametrize("edit, error, words", [
    (_corrupt_stream, CorruptStreamError, "bad.glb: bufferViews["),
    (lambda d, b: _primitive_ext(d).update(submesh=3), InputFormatError,
     "bad.glb: meshes[0].primitives[0]: submesh 3, the stream has 1"),
    (lambda d, b: _primitive_ext(d).update(sequence=1), InputFormatError,
     "bad.glb: meshes[0].primitives[0]: sequence 1, the file has 1"),
    (lambda d, b: d["extensions"][NAME]["sequences"][0].update(bufferView=99), InputFormatError,
     f"bad.glb: {NAME}.sequences[0] names bufferViews[99], which does not exist"),
    (lambda d, b: d["accessors"][0].update(count=7), InputFormatError,
     "bad.glb: accessors[0] (meshes[0].primitives[0]) must be 30 float VEC3"),
    (lambda d, b: _ranges(d)[0].update(frames=5), InputFormatError,
     f"bad.glb: {NAME}.sequences[0]: the ranges' frames must be integers >= 1 that add up to the stream's 6"),
    (lambda d, b: _ranges(d).append({"frames": 1, "animation": 0}), InputFormatError,
     f"bad.glb: {NAME}.sequences[0]: the ranges' frames"),
    (lambda d, b: d["meshes"][0]["primitives"][0].pop("extensions"), InputFormatError,
     f"bad.glb: no primitive uses {NAME}"),
    (lambda d, b: d.pop("extensions"), InputFormatError, f"bad.glb: the glTF object has no {NAME} sequences"),
])
def test_malformed_extension_files(tmp_path, capsys, edit, error, words):
    document, binary = split_glb(gx.encode(small_sequence()))
    binary = bytearray(binary)
    edit(document, binary)
    bad = tmp_path / "bad.glb"
    bad.write_bytes(pack_glb(document, bytes(binary)))
    with pytest.raises(error) as caught:
        gx.decode(bad.read_bytes(), str(bad))
    assert str(caught.value).startswith(str(tmp_path / words))
    assert main(["decode", str(bad), "-o", str(tmp_path / "out.glb")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"meshseq: error: {bad}") and err.count("\n") == 1
    assert not (tmp_path / "out.glb").exists()


def json_paths(node, prefix=()):
    """Every key/index path of a JSON value (the first three items of each list)."""
    yield prefix
    items = node.items() if isinstance(node, dict) else enumerate(node[:3]) if isinstance(node, list) else ()
    for key, value in items:
        yield from json_paths(value, prefix + (key,))


def test_any_json_value_of_the_wrong_kind_is_a_library_error():
    document, binary = split_glb(gx.encode(small_sequence(3)))
    tried = 0
    for path in json_paths(document):
        if not path or (path[0] == "accessors" and len(path) > 2 and path[2] in ("min", "max")):
            continue
        for value in ("x", -1, {}, "delete"):
            mutated = copy.deepcopy(document)
            parent = mutated
            for key in path[:-1]:
                parent = parent[key]
            if value != "delete":
                parent[path[-1]] = value
            elif isinstance(parent, dict):
                del parent[path[-1]]
            else:
                continue
            data = pack_glb(mutated, binary)
            for read in (gx.decode, gx.sequence):
                try:
                    read(data, "f.glb")
                except ms.MeshseqError as err:
                    assert str(err).startswith("f.glb: ")
            tried += 1
    assert tried > 150


def test_whole_asset_encoding_confines_buffers_like_load(tmp_path):
    """encode_asset reads external buffers under load's rules: a buffer one folder up is
    refused by default and read with resource_root= its parent, giving the same file as
    the .glb it was split from; limits= bounds what it reads."""
    document, binary = split_glb(shared_path("gltf/AnimatedMorphCube/AnimatedMorphCube.glb").read_bytes())
    document["buffers"] = [{"byteLength": len(binary), "uri": "../shared.bin"}]
    (tmp_path / "asset").mkdir()
    (tmp_path / "shared.bin").write_bytes(binary)
    (tmp_path / "asset" / "cube.gltf").write_text(json.dumps(document))
    (tmp_path / "cube.glb").write_bytes(pack_glb({**document, "buffers": [{"byteLength": len(binary)}]}, binary))
    with pytest.raises(InputFormatError, match="resolves outside the asset's folder"):
        gx.encode_asset(tmp_path / "asset" / "cube.gltf")
    trusted = gx.encode_asset(tmp_path / "asset" / "cube.gltf", resource_root=tmp_path)
    assert trusted == gx.encode_asset(tmp_path / "cube.glb")
    with pytest.raises(ms.LimitExceededError):
        gx.encode_asset(tmp_path / "asset" / "cube.gltf", resource_root=tmp_path,
                        limits=Limits(max_input_bytes=len(binary) - 1))
