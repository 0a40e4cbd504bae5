"""The web packages outside the browser: @meshseq/extension's rules (node unit tests),
@meshseq/gltf-transform against the Python reader of the extension, and the example's
static server."""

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


def test_extension_rules_node_unit_tests():
    node_package("@meshseq/extension")
    proc = run(["node", "--test", *map(str, sorted((PACKAGES / "extension" / "test").glob("*.test.mjs")))])
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "# fail 0" in proc.stdout


def glb_document(path: Path) -> dict:
    document, _ = gltf.parse_container(path.read_bytes(), path.name)
    return document


@pytest.mark.parametrize("sample", ["AnimatedMorphSphere/AnimatedMorphSphere.glb", "CesiumMan/CesiumMan.glb"])
def test_gltf_transform_reads_msq_glb_as_the_python_reader_does(tmp_path, sample):
    """glTF-Transform with the extension registered turns a .msq.glb into plain glTF that
    the Khronos validator accepts, that keeps the materials, textures and attributes, and
    whose every animation plays the same positions as the Python reader's plain glTF."""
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
    for key in ("materials", "textures", "images", "samplers", "animations"):
        assert len(plain.get(key, [])) == len(expected.get(key, [])), key
    attributes = [sorted(p["attributes"]) for m in plain["meshes"] for p in m["primitives"]]
    assert attributes == [sorted(p["attributes"]) for m in expected["meshes"] for p in m["primitives"]]
    for animation in range(len(expected["animations"])):
        played = gltf.load(ours, animation=animation)
        wanted = gltf.load(reference, animation=animation)
        np.testing.assert_array_equal(played.positions, wanted.positions)
        np.testing.assert_array_equal(played.faces, wanted.faces)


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
