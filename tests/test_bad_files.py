"""Malformed interchange files, each made in the test from a good one: the library
raises ``InputFormatError`` naming the file and the problem, and the command line
prints exactly that as one line, exits 1 and writes nothing."""

from __future__ import annotations

import json
import struct

import pytest

import meshseq_converters
from meshseq.cli import main
from meshseq_format.errors import InputFormatError
from meshseq_format.model import MeshSequence

from .test_converters_pointcache import FRAMES, pc2_bytes


def split_glb(data: bytes) -> tuple[dict, bytes]:
    """JSON and BIN chunk of a GLB (glTF 2.0 section 4.4: 12-byte header, then chunks)."""
    json_length, = struct.unpack_from("<I", data, 12)
    bin_length, = struct.unpack_from("<I", data, 20 + json_length)
    return json.loads(data[20:20 + json_length]), data[28 + json_length:28 + json_length + bin_length]


def pack_glb(document: dict, binary: bytes) -> bytes:
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def edited(good: bytes, edit) -> bytes:
    document, binary = split_glb(good)
    edit(document)
    return pack_glb(document, binary)


def set_in(path: tuple, value):
    def edit(document: dict) -> None:
        node = document
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


@pytest.fixture
def rigged(shared) -> bytes:
    return shared("gltf/RiggedSimple/RiggedSimple.glb").read_bytes()


GLB_CASES = [
    ("truncated.glb", lambda g: g[: len(g) // 2], "truncated GLB: header says 15104 bytes, file has 7552"),
    ("header.glb", lambda g: g[:10], "truncated GLB header (10 bytes)"),
    ("empty.glb", lambda g: b"", "empty file"),
    ("chunk.glb", lambda g: g[:12] + struct.pack("<I", 10**6) + g[16:],
     "truncated GLB: chunk at byte 12 needs 1000000 bytes, 15084 remain"),
    ("accessor.glb", lambda g: edited(g, set_in(("accessors", 0, "byteOffset"), 10**6)),
     r"accessors[0]: 564 elements of 2 bytes (stride 2) from offset 1000000 overrun bufferViews[0] (1128 bytes)"),
    ("view.glb", lambda g: edited(g, set_in(("bufferViews", 0, "byteLength"), 10**8)),
     "bufferViews[0] spans bytes 10008..100010008 but its buffer has 11136"),
    ("joint.glb", lambda g: edited(g, set_in(("skins", 0, "joints", 1), 99)),
     "skins[0].joints[1] is node 99, which does not exist (5 nodes defined)"),
    ("negative-joint.glb", lambda g: edited(g, set_in(("skins", 0, "joints", 0), -1)),
     "skins[0].joints[0] is node -1, which does not exist"),
    ("version.glb", lambda g: edited(g, set_in(("asset", "version"), "1.0")), "glTF asset version 1.0"),
    ("asset.glb", lambda g: edited(g, set_in(("asset",), "2.0")), "glTF asset version (missing)"),
]


@pytest.mark.parametrize("name, make, words", GLB_CASES, ids=[c[0] for c in GLB_CASES])
def test_bad_glb(tmp_path, rigged, capsys, name, make, words):
    bad = tmp_path / name
    bad.write_bytes(make(rigged))
    with pytest.raises(InputFormatError) as caught:
        meshseq_converters.load(bad)
    message = str(caught.value)
    assert message.startswith(f"{bad}: ") and words in message
    assert main(["convert", str(bad), str(tmp_path / "out.npz")]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err == f"meshseq: error: {caught.value}\n"
    assert not (tmp_path / "out.npz").exists()


def test_gltf_json_syntax_error(tmp_path, shared, capsys):
    text = shared("gltf/SimpleSkin/SimpleSkin.gltf").read_text()
    bad = tmp_path / "syntax.gltf"
    bad.write_text(text.replace("}", "},", 1))
    with pytest.raises(InputFormatError, match=r"syntax\.gltf: not valid glTF JSON \(.*line \d+ column \d+"):
        meshseq_converters.load(bad)
    assert main(["encode", str(bad), "-o", str(tmp_path / "x.msq")]) == 1
    out, err = capsys.readouterr()
    assert err.startswith(f"meshseq: error: {bad}: not valid glTF JSON") and err.count("\n") == 1
    assert not (tmp_path / "x.msq").exists()


def test_mismatched_obj_frames(tmp_path, capsys):
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "frame_1.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "f" / "frame_2.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 3 2\n")
    (tmp_path / "f" / "frame_10.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\n")
    assert main(["convert", str(tmp_path / "f"), str(tmp_path / "out.npz")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{tmp_path / 'f' / 'frame_2.obj'}: frame 1 has different faces from frame 0" in err
    (tmp_path / "f" / "frame_2.obj").unlink()
    with pytest.raises(InputFormatError,
                       match=r"frame_10\.obj: frame 1 has 4 vertices, frame 0 \(.*frame_1\.obj\) has 3"):
        meshseq_converters.load(tmp_path / "f")


@pytest.mark.parametrize("name, make, words", [
    ("cut.pc2", lambda b: b[:-12], "truncated: the header's 2 samples x 4 points need 96 bytes of points, "
                                   "the file has 84"),
    ("count.pc2", lambda b: b[:16] + struct.pack("<i", 5) + b[20:],
     "truncated: the header's 2 samples x 5 points need 120 bytes "
                                                                      "of points, the file has 96"),
])
def test_bad_point_cache(tmp_path, capsys, name, make, words):
    base = tmp_path / "base.obj"
    meshseq_converters.save(MeshSequence(FRAMES[:1], [[0, 1, 2], [0, 2, 3]]), base)
    bad = tmp_path / name
    bad.write_bytes(make(pc2_bytes(FRAMES)))
    assert main(["convert", str(bad), str(tmp_path / "out.npz"), "--base", str(base)]) == 1
    assert capsys.readouterr().err == f"meshseq: error: {bad}: {words}\n"
    assert not (tmp_path / "out.npz").exists()
