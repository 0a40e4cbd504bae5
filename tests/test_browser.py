"""The example viewer in headless Chromium (software WebGL through SwiftShader).

Encoder-made ``.msq.glb`` files are played through the three.js GLTFLoader plugin (morph
targets driven by AnimationMixer) and through the streaming player.  At several frame
times the vertex positions three.js plays must equal the Python decoder's frame exactly
(both follow the spec's float32 dequantisation), and the screenshot must show the mesh
where the Python frame, projected with the page's camera, says it is.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from meshseq_format import gltf_extension
from tests.conftest import PROJECT_ROOT, node_package, shared_path

PIL = pytest.importorskip("PIL.Image", reason="Pillow (a matplotlib dependency of the test extra) is missing")
from PIL import Image, ImageDraw  # noqa: E402


def chromium() -> str:
    """Debian's headless Chromium; skip without it (under CI, where .ci/run installs it, fail)."""
    for name in ("chromium-headless-shell", "chromium"):
        found = shutil.which(name)
        if found:
            return found
    message = "chromium-headless-shell not installed (apt-get install chromium-headless-shell)"
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(message + " (CI=true: .ci/run installs it)")
    pytest.skip(message)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(base URL, data folder): the project root, and the data folder under /data/."""
    node_package("three")
    node_package("puppeteer-core")
    data = tmp_path_factory.mktemp("served")
    server = subprocess.Popen(["node", str(PROJECT_ROOT / "js" / "examples" / "serve.mjs"), "--data", str(data)],
                              stdout=subprocess.PIPE, text=True)
    try:
        base = server.stdout.readline().strip()
        assert base.startswith("http://127.0.0.1:"), base
        yield base, data
    finally:
        server.terminate()
        server.wait(timeout=10)


def encode_extension(source: Path, out: Path, *options: str) -> Path:
    """``meshseq encode SOURCE -o OUT --gltf-extension`` (the command a user runs)."""
    proc = subprocess.run([sys.executable, "-m", "meshseq_format", "encode", str(source), "-o", str(out),
                           "--gltf-extension", *options], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out


def play(base: str, items: list[dict]) -> list[dict]:
    request = {"chromium": chromium(), "page": base + "js/examples/viewer.html", "items": items}
    proc = subprocess.run(["node", str(PROJECT_ROOT / "tests" / "js" / "browser_play.mjs")], cwd=PROJECT_ROOT,
                          input=json.dumps(request), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def checked_times(times: np.ndarray) -> tuple[list[int], list[float]]:
    """Frames to check (first, second, middle, last but one) and a time inside each
    frame's interval, so that STEP sampling shows exactly that frame whatever the
    float32 rounding of the key times."""
    frames = sorted({0, 1, len(times) // 2, len(times) - 2})
    return frames, [float(times[k] + (times[k + 1] - times[k]) / 2) if k else 0.0 for k in frames]


def played_positions(frame: dict) -> np.ndarray:
    """(V, 3) float32 positions of all meshes, in scene order."""
    return np.concatenate([np.frombuffer(base64.b64decode(mesh["positions"]), "<f4").reshape(-1, 3)
                           for mesh in frame["meshes"]])


def expected_mask(frame: dict, positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Pixels covered by the Python frame's triangles, projected with the page's camera
    and the (single) mesh's world matrix."""
    (mesh,) = frame["meshes"]
    matrix = (np.asarray(frame["viewProjection"]).reshape(4, 4).T @ np.asarray(mesh["matrixWorld"]).reshape(4, 4).T)
    clip = np.c_[positions.astype(np.float64), np.ones(len(positions))] @ matrix.T
    ndc = clip[:, :2] / clip[:, 3:4]
    pixels = np.c_[(ndc[:, 0] + 1) / 2 * frame["width"], (1 - ndc[:, 1]) / 2 * frame["height"]]
    image = Image.new("1", (frame["width"], frame["height"]))
    draw = ImageDraw.Draw(image)
    for triangle in pixels[faces]:
        draw.polygon([tuple(p) for p in triangle], fill=1)
    return np.asarray(image, dtype=bool)


def shown_mask(screenshot: str) -> np.ndarray:
    """Pixels that differ from the background (the corner colour)."""
    rgb = np.asarray(Image.open(screenshot).convert("RGB"), dtype=np.int16)
    return np.abs(rgb - rgb[0, 0]).max(axis=2) > 8


def check_screenshot(frame: dict, positions: np.ndarray, faces: np.ndarray) -> None:
    shown = shown_mask(frame["screenshot"])
    expected = expected_mask(frame, positions, faces)
    assert expected.sum() > 2000, "the mesh should fill a good part of the view"
    overlap = (shown & expected).sum()
    assert overlap / expected.sum() > 0.95, f"{frame['screenshot']}: mesh not drawn where expected"
    assert (shown & ~expected).sum() / shown.sum() < 0.05, f"{frame['screenshot']}: pixels drawn off the mesh"


@pytest.mark.parametrize("mode", ["morph", "stream"])
@pytest.mark.parametrize("sample", ["AnimatedMorphSphere/AnimatedMorphSphere.glb", "CesiumMan/CesiumMan.glb"])
def test_viewer_plays_msq_glb_exactly(served, tmp_path, sample, mode):
    base, data = served
    source = shared_path(f"gltf/{sample}")
    name = Path(sample).stem.lower() + ".msq.glb"
    file = data / name
    if not file.exists():
        encode_extension(source, file)
    seq = gltf_extension.sequence(file.read_bytes())
    times = seq.times if seq.times is not None else np.arange(seq.n_frames) / seq.fps
    frames, seconds = checked_times(times)
    (result,) = play(base, [{"url": f"/data/{name}", "mode": mode, "times": seconds,
                             "screenshots": str(tmp_path / f"{name}-{mode}")}])
    assert result["state"]["frames"] == seq.n_frames
    assert result["state"]["vertices"] == seq.n_vertices
    for k, frame in zip(frames, result["frames"], strict=True):
        played = played_positions(frame)
        np.testing.assert_array_equal(played, seq.positions[k], err_msg=f"frame {k} ({mode})")
        check_screenshot(frame, seq.positions[k], seq.faces)
