"""The web packages outside the browser: node unit tests of @meshseq/extension's rules
and @meshseq/three's player, @meshseq/gltf-transform against the Python reader of the
extension, and the example's static server."""

from __future__ import annotations

import http.client
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from meshseq_converters import gltf, gltf_extension
from tests.conftest import PROJECT_ROOT, node_package, shared_path
from tests.test_browser import encode_extension

PACKAGES = PROJECT_ROOT / "js" / "packages"


def run(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=600, **kwargs)


@pytest.mark.parametrize("package", ["extension", "three"])
def test_node_unit_tests(package):
    """@meshseq/extension's rules and @meshseq/three's player clock against hand-worked values."""
    node_package(f"@meshseq/{package}")
    node_package("three")
    proc = run(["node", "--test", *map(str, sorted((PACKAGES / package / "test").glob("*.test.mjs")))])
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "# fail 0" in proc.stdout


def glb_document(path: Path) -> dict:
    document, _ = gltf.parse_container(path.read_bytes(), path.name)
    return document


def plain_contents(path: Path) -> dict:
    """What a plain morph-target glTF plays, read independently of its layout (strides,
    sparse accessors, accessor order): per primitive its POSITION, NORMAL, indices and
    target arrays; per animation its weights channels (node name, interpolation, key times,
    weights)."""
    document = gltf._Document(str(path))
    raw = document.raw
    primitives = []
    for mesh in raw["meshes"]:
        for primitive in mesh["primitives"]:
            attributes = {name: document.accessor(index) for name, index in primitive["attributes"].items()
                          if name in ("POSITION", "NORMAL")}
            attributes["indices"] = document.accessor(primitive["indices"])
            attributes["targets"] = [{name: document.accessor(i) for name, i in target.items()}
                                     for target in primitive.get("targets", [])]
            primitives.append(attributes)
    animations = []
    for animation in raw.get("animations", []):
        channels = []
        for channel in animation["channels"]:
            if channel["target"]["path"] != "weights":
                continue
            sampler = animation["samplers"][channel["sampler"]]
            channels.append((raw["nodes"][channel["target"]["node"]].get("name"),
                             sampler.get("interpolation", "LINEAR"),
                             document.accessor(sampler["input"]), document.accessor(sampler["output"])))
        animations.append((animation.get("name"), len(animation["channels"]), channels))
    return {"primitives": primitives, "animations": animations}


@pytest.mark.parametrize("sample", ["AnimatedMorphSphere/AnimatedMorphSphere.glb", "CesiumMan/CesiumMan.glb"])
def test_gltf_transform_reads_msq_glb_as_the_python_reader_does(tmp_path, sample):
    """glTF-Transform with the extension registered turns a .msq.glb into plain glTF that
    the Khronos validator accepts, that keeps the materials, textures and attributes, and
    that holds the Python reader's plain glTF: the same positions, indices and targets
    bit for bit, the same weights channels and key times (normals, computed by each side,
    to float32 rounding)."""
    node_package("@gltf-transform/core")
    node_package("@meshseq/gltf-transform")
    encoded = encode_extension(shared_path(f"gltf/{sample}"), tmp_path / "asset.msq.glb")
    ours = tmp_path / "gltf-transform.glb"
    proc = run(["node", str(PROJECT_ROOT / "tests" / "js" / "gltf_transform_plain.mjs"), str(encoded), str(ours)])
    assert proc.returncode == 0, proc.stderr
    reference = tmp_path / "python.glb"
    reference.write_bytes(gltf.glb_bytes(*gltf_extension.decode(encoded.read_bytes())))

    (report,) = json.loads(run(["node", str(PROJECT_ROOT / "tests" / "js" / "validate.mjs"), str(ours)]).stdout)
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"][:10]
    plain, expected = glb_document(ours), glb_document(reference)
    assert "extensionsUsed" not in plain and "extensionsRequired" not in plain
    for key in ("materials", "textures", "images", "samplers", "animations", "nodes"):
        assert len(plain.get(key, [])) == len(expected.get(key, [])), key
    attributes = [sorted(p["attributes"]) for m in plain["meshes"] for p in m["primitives"]]
    assert attributes == [sorted(p["attributes"]) for m in expected["meshes"] for p in m["primitives"]]

    ours_plays, python_plays = plain_contents(ours), plain_contents(reference)
    for got, want in zip(ours_plays["primitives"], python_plays["primitives"], strict=True):
        np.testing.assert_array_equal(got["POSITION"], want["POSITION"])
        np.testing.assert_array_equal(got["indices"], want["indices"])
        assert len(got["targets"]) == len(want["targets"])
        for got_target, want_target in zip(got["targets"], want["targets"]):
            np.testing.assert_array_equal(got_target["POSITION"], want_target["POSITION"])
        if "NORMAL" in want:
            np.testing.assert_allclose(got["NORMAL"], want["NORMAL"], atol=1e-6)
            for got_target, want_target in zip(got["targets"], want["targets"]):
                np.testing.assert_allclose(got_target["NORMAL"], want_target["NORMAL"], atol=1e-6)
    for (name, n_channels, channels), (want_name, want_n, want_channels) in zip(
            ours_plays["animations"], python_plays["animations"], strict=True):
        assert (name, n_channels, len(channels)) == (want_name, want_n, len(want_channels))
        for (node, interpolation, keys, weights), (want_node, want_interpolation, want_keys, want_weights) in zip(
                channels, want_channels):
            assert (node, interpolation) == (want_node, want_interpolation)
            np.testing.assert_array_equal(keys, want_keys)
            np.testing.assert_array_equal(weights, want_weights)


@pytest.fixture
def server(tmp_path):
    node_package("three")
    data = tmp_path / "data"
    data.mkdir()
    (data / "asset.msq.glb").write_bytes(b"glTF stand-in")
    (data / "escape").symlink_to(PROJECT_ROOT / "pyproject.toml")
    proc = subprocess.Popen(["node", str(PROJECT_ROOT / "js" / "examples" / "serve.mjs"), "--data", str(data)],
                            stdout=subprocess.PIPE, text=True)
    try:
        port = int(proc.stdout.readline().strip().rsplit(":", 1)[1].rstrip("/"))
        yield port
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def get(port: int, path: str, method: str = "GET") -> tuple[int, str, bytes]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    connection.request(method, path)
    response = connection.getresponse()
    return response.status, response.getheader("Content-Type", ""), response.read()


def test_static_server_serves_its_two_roots_and_nothing_else(server):
    status, kind, body = get(server, "/js/examples/viewer.html")
    assert (status, kind) == (200, "text/html; charset=utf-8") and b"importmap" in body
    assert get(server, "/data/asset.msq.glb")[::2] == (200, b"glTF stand-in")
    assert get(server, "/js/packages/three/src/index.js")[1].startswith("text/javascript")
    for outside in ("/%2e%2e/%2e%2e/etc/passwd", "/data/%2e%2e/%2e%2e/etc/passwd", "/data/escape", "/nothing-here"):
        assert get(server, outside)[0] == 404, outside
    assert get(server, "/js/examples/viewer.html", method="POST")[0] == 405
