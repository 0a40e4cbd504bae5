"""The MSQ_mesh_sequence_compression glTF extension: the file's layout against the
extension's README and JSON schema, restore equal to the plain export of the decoded
stream, the Khronos validator on both files, the fallback read by our importer, sizes,
the command line and malformed extension files."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import referencing

import meshseq_converters
import meshseq_format as ms
from meshseq_converters import gltf
from meshseq_converters import gltf_extension as gx
from meshseq.cli import main
from meshseq_format.errors import CorruptStreamError, InputFormatError
from meshseq_format.model import MeshSequence, SubMesh

from .conftest import PROJECT_ROOT
from .test_bad_files import pack_glb, split_glb
from .test_cli import small_sequence
from .test_converters_gltf_export import document_array, validate

NAME = "MSQ_mesh_sequence_compression"
SCHEMA = PROJECT_ROOT / "spec" / "extensions" / NAME / "schema" / f"mesh.primitive.{NAME}.schema.json"


def views_stripped(document: dict) -> dict:
    """The document without its buffer layout (bufferViews, buffers, accessor offsets)."""
    out = copy.deepcopy(document)
    out.pop("bufferViews", None)
    out.pop("buffers", None)
    for accessor in out.get("accessors", []):
        accessor.pop("bufferView", None)
        accessor.pop("byteOffset", None)
        for block in ("indices", "values"):
            accessor.get("sparse", {}).get(block, {}).pop("bufferView", None)
    return out



@pytest.fixture(scope="module")
def box():
    return meshseq_converters.load(shared_box())


def shared_box() -> Path:
    from .conftest import shared_path
    return shared_path("gltf/BoxAnimated/BoxAnimated.glb")


def points_and_empty() -> MeshSequence:
    """Sub-meshes the exporter treats specially: one without faces (a POINTS primitive)
    and one without vertices (no primitive at all), before a quad."""
    base = np.array([[3, 0, 0], [3, 1, 0], [4, 0, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    positions = np.stack([base + [0, 0, 0.1 * t] * base[:, :1] for t in range(4)])
    subs = (SubMesh("pts", 0, 3, 0, 0, "p"), SubMesh("empty", 3, 0, 0, 0, "e"), SubMesh("quad", 3, 4, 0, 2, "q"))
    return MeshSequence(positions, [[3, 4, 5], [3, 5, 6]], submeshes=subs)


@pytest.mark.parametrize("which, submeshes", [("small", [0]), ("box", [0, 1]), ("points_and_empty", [0, 2])])
def test_restore_equals_the_plain_export_of_the_decoded_stream(request, which, submeshes):
    if which == "box":
        seq = request.getfixturevalue("box")
    else:
        seq = {"small": small_sequence, "points_and_empty": points_and_empty}[which]()
    data = gx.encode(seq)
    document, binary = gx.decode(data, "x.glb")
    plain = gltf.build(ms.decode(ms.encode(seq)))
    assert views_stripped(document) == views_stripped(plain.document)
    for index in range(len(plain.document["accessors"])):
        ours, theirs = document_array(document, binary, index), document_array(plain.document, plain.binary, index)
        assert ours.dtype == theirs.dtype and np.array_equal(ours, theirs)
    decoded = gx.sequence(data, "x.glb")
    assert np.array_equal(decoded.positions, ms.decode(ms.encode(seq)).positions)
    assert decoded.submeshes == ms.decode(ms.encode(seq)).submeshes
    primitives = [p for mesh in split_glb(data)[0]["meshes"] for p in mesh["primitives"]]
    assert [p["extensions"][NAME]["submesh"] for p in primitives] == submeshes


def test_layout_follows_the_readme_and_schema(box):
    data = gx.encode(box, ms.EncodeOptions(bits=10))
    document, binary = split_glb(data)
    assert document["extensionsUsed"] == document["extensionsRequired"] == [NAME]
    primitives = [p for mesh in document["meshes"] for p in mesh["primitives"]]
    assert len(primitives) == 2
    base_schemas = {"glTFid.schema.json": {"type": "integer", "minimum": 0},   # stand-ins for the
                    "glTFProperty.schema.json": {"type": "object"}}            # core glTF schemas
    registry = referencing.Registry().with_resources(
        (uri, referencing.Resource.from_contents(s, default_specification=referencing.jsonschema.DRAFT202012))
        for uri, s in base_schemas.items())
    validator = jsonschema.Draft202012Validator(json.loads(SCHEMA.read_text()), registry=registry)
    stream_view = primitives[0]["extensions"][NAME]["bufferView"]
    for k, primitive in enumerate(primitives):
        ext = primitive["extensions"][NAME]
        validator.validate(ext)
        assert ext == {"bufferView": stream_view, "submesh": k}
        assert len(primitive["targets"]) == box.n_frames - 1
        for index in [primitive["attributes"]["POSITION"], primitive["indices"]] + \
                [t["POSITION"] for t in primitive["targets"]]:
            assert "bufferView" not in document["accessors"][index]
    view = document["bufferViews"][stream_view]
    stream = binary[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]
    assert stream == ms.encode(box, ms.EncodeOptions(bits=10))
    with pytest.raises(jsonschema.ValidationError):
        validator.validate({"bufferView": 0})
    # every morph target's min/max are those of the decoded frame minus frame 0
    decoded = ms.decode(stream)
    sub = decoded.submeshes[1]
    part = slice(sub.vertex_start, sub.vertex_start + sub.vertex_count)
    target = document["accessors"][primitives[1]["targets"][4]["POSITION"]]
    delta = decoded.positions[5, part] - decoded.positions[0, part]
    assert target["min"] == delta.min(axis=0).tolist() and target["max"] == delta.max(axis=0).tolist()


def test_validator_and_sizes_on_cesium_man(tmp_path, shared):
    asset = shared("gltf/CesiumMan/CesiumMan.glb")
    seq = meshseq_converters.load(asset)
    files = {"ext": gx.encode(seq), "fallback": gx.encode(seq, fallback=True)}
    files["restored"] = gltf.glb_bytes(*gx.decode(files["ext"], "ext"))
    plain = gltf.build(seq)
    files["plain"] = gltf.glb_bytes(plain.document, plain.binary)
    paths = []
    for name, data in files.items():
        paths.append(tmp_path / f"{name}.glb")
        paths[-1].write_bytes(data)
    reports = {Path(r["file"]).stem: r for r in validate(paths)}
    for name in ("restored", "plain"):
        assert (reports[name]["numErrors"], reports[name]["numWarnings"]) == (0, 0), reports[name]["messages"]
    for name in ("ext", "fallback"):
        report = reports[name]
        assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"]
        assert {m["code"] for m in report["messages"]} == {"UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"}
    # 59 frames x 3,273 vertices: the stream replaces 2.3 MB of morph targets
    assert len(files["ext"]) * 10 < len(files["plain"])
    assert len(files["fallback"]) > len(files["plain"])


def test_fallback_is_what_loaders_without_the_extension_see(tmp_path, box):
    (tmp_path / "fallback.glb").write_bytes(gx.encode(box, fallback=True))
    (tmp_path / "required.glb").write_bytes(gx.encode(box))
    seen = gltf.load(tmp_path / "fallback.glb")   # the plain glTF reader: no extension support
    frames = gx.sequence((tmp_path / "required.glb").read_bytes()).positions
    # frame 0 plus a float32 delta: equal up to that sum's float32 rounding
    assert np.all(np.abs(seen.positions - frames) <= np.spacing(np.abs(frames) + np.abs(frames[:1])))
    with pytest.raises(InputFormatError, match=f"required.glb: requires unsupported extension.*{NAME}"):
        gltf.load(tmp_path / "required.glb")
    # the registry recognises the extension by content, whatever the name, and decodes the stream
    for name in ("fallback.glb", "required.glb"):
        assert meshseq_converters.detect(tmp_path / name).name == "msq.glb"
        assert np.array_equal(meshseq_converters.load(tmp_path / name).positions, frames)
    assert gltf.glb_bytes(*gx.decode((tmp_path / "fallback.glb").read_bytes())) == \
        gltf.glb_bytes(*gx.decode((tmp_path / "required.glb").read_bytes()))


def test_cli_encode_decode_and_read(tmp_path, capsys):
    asset = shared_box()
    out = tmp_path / "box.msq.glb"
    assert main(["encode", str(asset), "-o", str(out), "--gltf-extension", "--bits", "11"]) == 0
    assert out.read_bytes() == gx.encode(meshseq_converters.load(asset), ms.EncodeOptions(bits=11))
    assert main(["decode", str(out), "-o", str(tmp_path / "plain.glb")]) == 0
    assert (tmp_path / "plain.glb").read_bytes() == gltf.glb_bytes(*gx.decode(out.read_bytes()))
    assert main(["decode", str(out), "-o", str(tmp_path / "frames.npz")]) == 0
    assert main(["convert", str(out), str(tmp_path / "again.npz")]) == 0
    for name in ("frames.npz", "again.npz"):
        assert np.array_equal(meshseq_converters.load(tmp_path / name).positions, gx.sequence(out.read_bytes()).positions)
    capsys.readouterr()
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    stream = gx.stream(out.read_bytes())
    assert stream[:8] == b"\x89MSQ\r\n\x1a\n" and info["file_bytes"] == len(stream) < out.stat().st_size
    assert info["bits"] == 11 and NAME in info["container"]
    assert main(["encode", str(asset), "-o", str(tmp_path / "x.msq"), "--gltf-extension"]) == 2
    assert main(["encode", str(asset), "-o", str(tmp_path / "x.msq"), "--gltf-fallback"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"meshseq: error: --gltf-extension writes a .glb file, not {tmp_path / 'x.msq'}",
                   "meshseq: error: --gltf-fallback applies with --gltf-extension only"]


def _corrupt_stream(document: dict, binary: bytes) -> None:
    view = document["bufferViews"][document["meshes"][0]["primitives"][0]["extensions"][NAME]["bufferView"]]
    middle = view["byteOffset"] + view["byteLength"] // 2
    binary[middle] ^= 0xFF


@pytest.mark.parametrize("edit, error, words", [
    (_corrupt_stream, CorruptStreamError, "bad.glb: bufferViews["),
    (lambda d, b: d["meshes"][0]["primitives"][0]["targets"].pop(), InputFormatError,
     "bad.glb: meshes[0].primitives[0] has 4 morph targets, the stream 6 frames"),
    (lambda d, b: d["meshes"][0]["primitives"][0]["extensions"][NAME].update(submesh=3), InputFormatError,
     "bad.glb: meshes[0].primitives[0]: submesh 3, the stream has 1"),
    (lambda d, b: d["meshes"][0]["primitives"][0]["extensions"][NAME].update(bufferView=99), InputFormatError,
     "bad.glb: MSQ_mesh_sequence_compression names bufferViews[99], which does not exist"),
    (lambda d, b: d["accessors"][0].update(count=7), InputFormatError,
     "bad.glb: accessors[0] (meshes[0].primitives[0]) must be 30 float VEC3"),
    (lambda d, b: d["meshes"][0]["primitives"][0].pop("extensions"), InputFormatError,
     "bad.glb: no primitive uses MSQ_mesh_sequence_compression"),
])
def test_malformed_extension_files(tmp_path, capsys, edit, error, words):
    good = gx.encode(small_sequence())
    document, binary = split_glb(good)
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
    assert tried > 250
