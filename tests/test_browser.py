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
from PIL import Image, ImageDraw  # Pillow comes with matplotlib (the test extra)

from meshseq_converters import gltf, gltf_extension, msq
from tests.conftest import PROJECT_ROOT, node_package, shared_path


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


def encode_extension(source: Path, out: Path) -> Path:
    """``meshseq encode SOURCE -o OUT.msq.glb`` (the command a user runs; the suffix asks
    for the extension)."""
    proc = subprocess.run([sys.executable, "-m", "meshseq", "encode", str(source), "-o", str(out)],
                          cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out


def play(base: str, items: list[dict]) -> list[dict]:
    request = {"chromium": chromium(), "page": base + "js/examples/viewer.html", "items": items}
    proc = subprocess.run(["node", str(PROJECT_ROOT / "tests" / "js" / "browser_play.mjs")], cwd=PROJECT_ROOT,
                          input=json.dumps(request), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def float32_at_most(x: float) -> float:
    """The largest float32 not above ``x`` (how the extension writes key times)."""
    nearest = np.float32(x)
    return float(nearest if nearest <= x else np.nextafter(nearest, np.float32(-np.inf)))


def checked_frames(document: dict, frame_times: np.ndarray) -> list[tuple[str, list[int], list[float]]]:
    """Per range of the file's one sequence: the name three.js gives its animation, the
    stream frames to check (first, second, middle, last of the range) and their key times
    as the extension's spec defines them, where a player shows exactly that frame."""
    (sequence,) = document["extensions"]["MSQ_mesh_sequence_compression"]["sequences"]
    out = []
    first = 0
    animations = document.get("animations", [])
    created = len(animations)
    for r in sequence["ranges"]:
        n = r["frames"]
        picked = sorted({0, min(1, n - 1), n // 2, n - 1})
        keys = [float32_at_most(r.get("start", 0.0) + frame_times[first + k] - frame_times[first]) for k in picked]
        if "animation" in r:  # GLTFLoader's clip name: the animation's, else animation_<index>
            clip = animations[r["animation"]].get("name") or f"animation_{r['animation']}"
        else:  # an animation the loader appends after the document's
            clip = r.get("name") or f"animation_{created}"
            created += 1
        out.append((clip, [first + k for k in picked], keys))
        first += n
    return out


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


def textured(screenshot: str) -> bool:
    """Whether the drawn mesh shows saturated colours (CesiumMan's texture is blue and green
    on white; the untextured default material is grey)."""
    rgb = np.asarray(Image.open(screenshot).convert("RGB"), dtype=np.float64)
    mesh = shown_mask(screenshot)
    saturation = rgb.max(axis=2) - rgb.min(axis=2)
    return bool((saturation[mesh] > 60).mean() > 0.1)


def check_screenshot(frame: dict, positions: np.ndarray, faces: np.ndarray) -> None:
    shown = shown_mask(frame["screenshot"])
    expected = expected_mask(frame, positions, faces)
    assert expected.sum() > 2000, "the mesh should fill a good part of the view"
    overlap = (shown & expected).sum()
    assert overlap / expected.sum() > 0.95, f"{frame['screenshot']}: mesh not drawn where expected"
    assert (shown & ~expected).sum() / shown.sum() < 0.05, f"{frame['screenshot']}: pixels drawn off the mesh"


def multi_animation_cesium_man(folder: Path) -> Path:
    """CesiumMan (textured, skinned) with a second animation, "Upper", that plays only the
    channels of the first half of its joints: two ranges whose frames differ."""
    document, binary = gltf.parse_container(shared_path("gltf/CesiumMan/CesiumMan.glb").read_bytes(), "CesiumMan")
    (walk,) = document["animations"]
    walk["name"] = "Walk"
    joints = document["skins"][0]["joints"]
    upper = set(joints[: len(joints) // 2])
    channels = [c for c in walk["channels"] if c["target"]["node"] in upper]
    samplers = sorted({c["sampler"] for c in channels})
    document["animations"].append({
        "name": "Upper",
        "samplers": [walk["samplers"][i] for i in samplers],
        "channels": [{**c, "sampler": samplers.index(c["sampler"])} for c in channels],
    })
    path = folder / "CesiumManTwoClips.glb"
    path.write_bytes(gltf.glb_bytes(document, binary))
    return path


SAMPLES = {
    "AnimatedMorphSphere": lambda folder: shared_path("gltf/AnimatedMorphSphere/AnimatedMorphSphere.glb"),
    "CesiumMan": lambda folder: shared_path("gltf/CesiumMan/CesiumMan.glb"),
    "CesiumManTwoClips": multi_animation_cesium_man,
    "samba": lambda folder: shared_path("seq/samba/samba.obj.tar.xz"),
}
TEXTURED = {"CesiumMan", "CesiumManTwoClips"}


@pytest.fixture(scope="module")
def encoded(served):
    """sample name -> its .msq.glb in the served folder, encoded on first use."""
    _, data = served

    def make(sample: str) -> Path:
        out = data / f"{sample}.msq.glb"
        if not out.exists():
            encode_extension(SAMPLES[sample](data), out)
        return out
    return make


MODES = ("morph", "morph-worker", "stream")  # plugin (decoding in the page, in a worker), player


@pytest.mark.parametrize("sample", sorted(SAMPLES))
def test_viewer_plays_msq_glb_exactly(served, encoded, tmp_path, sample):
    """Every range of the file, in every mode: at the first, second, middle and last frame's
    key time the played positions are the Python decoder's frame, bit for bit, and the
    screenshot shows the mesh where that frame projects (with its texture, if any)."""
    base, _ = served
    file = encoded(sample)
    data = file.read_bytes()
    document, _ = gltf.parse_container(data, file.name)
    seq = gltf_extension.sequence(data)
    frame_times = seq.times if seq.times is not None else np.arange(seq.n_frames) / seq.fps
    ranges = checked_frames(document, frame_times)
    cases = [(mode, frames) for mode in MODES for _, frames, _ in ranges]
    items = [{"url": f"/data/{file.name}", "mode": mode, "clip": clip, "times": keys,
              "screenshots": str(tmp_path / f"{sample}-{mode}-{r}")}
             for mode in MODES for r, (clip, _, keys) in enumerate(ranges)]
    results = play(base, items)
    for (mode, frames), result in zip(cases, results, strict=True):
        assert (result["state"]["frames"], result["state"]["vertices"]) == (seq.n_frames, seq.n_vertices)
        for k, frame in zip(frames, result["frames"], strict=True):
            np.testing.assert_array_equal(played_positions(frame), seq.positions[k],
                                          err_msg=f"{sample} frame {k} ({mode})")
            check_screenshot(frame, seq.positions[k], seq.faces)
            if sample in TEXTURED:
                assert textured(frame["screenshot"]), f"{frame['screenshot']}: no texture colours on the mesh"


def test_player_plays_raw_msq_exactly(served, encoded, tmp_path):
    """A raw .msq stream (no glTF around it) plays through the streaming player."""
    base, data = served
    stream = data / "samba.msq"
    stream.write_bytes(gltf_extension.stream(encoded("samba").read_bytes()))
    seq = msq.load(stream)
    frame_times = seq.times if seq.times is not None else np.arange(seq.n_frames) / seq.fps
    frames = [0, 1, seq.n_frames // 2, seq.n_frames - 1]
    keys = [float32_at_most(frame_times[k] - frame_times[0]) for k in frames]
    (result,) = play(base, [{"url": "/data/samba.msq", "mode": "stream", "times": keys,
                             "screenshots": str(tmp_path / "samba-raw")}])
    assert result["state"]["mode"] == "stream" and result["state"]["bytes"] == stream.stat().st_size
    for k, frame in zip(frames, result["frames"], strict=True):
        np.testing.assert_array_equal(played_positions(frame), seq.positions[k], err_msg=f"frame {k}")
        check_screenshot(frame, seq.positions[k], seq.faces)


PYTHON_KINDS = {"NotAStreamError": "not-a-stream", "UnsupportedVersionError": "unsupported",
                "CorruptStreamError": "corrupt", "LimitExceededError": "limit"}


def test_viewer_refuses_damaged_files_with_the_decoders_error(served, encoded):
    """Hostile input: a truncated stream, bytes that are no stream, and a .msq.glb whose
    ranges do not tile its stream are refused with a clear error on the page, of the kind
    the Python decoder gives the same bytes."""
    base, data = served
    stream = gltf_extension.stream(encoded("AnimatedMorphSphere").read_bytes())
    files = {"truncated.msq": stream[: len(stream) // 2], "noise.msq": bytes(range(256)) * 4}
    for name, payload in files.items():
        (data / name).write_bytes(payload)
    document, binary = gltf.parse_container(encoded("AnimatedMorphSphere").read_bytes(), "sphere")
    document["extensions"]["MSQ_mesh_sequence_compression"]["sequences"][0]["ranges"][0]["frames"] += 1
    (data / "bad-ranges.msq.glb").write_bytes(gltf.glb_bytes(document, binary))

    items = [{"url": f"/data/{name}", "mode": "stream", "times": []} for name in files]
    items += [{"url": "/data/bad-ranges.msq.glb", "mode": mode, "times": []} for mode in MODES]
    results = play(base, items)
    for name, result in zip(files, results):
        with pytest.raises(Exception) as python:
            msq.load(data / name)
        assert result["error"]["kind"] == PYTHON_KINDS[type(python.value).__name__], (name, result, python.value)
        assert result["shown"].startswith(result["error"]["kind"] + ": ")
    for result in results[len(files):]:
        assert result["error"]["kind"] is None, result
        assert "ranges cover" in result["shown"] or "does not fit" in result["shown"], result
