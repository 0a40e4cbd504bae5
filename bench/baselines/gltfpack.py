"""gltfpack (npm ``gltfpack``) on the glTF our exporter writes, as a glTF user would.

``meshseq_converters.save`` writes the sequence as ``.glb``: frame 0 as POSITION and one morph
target per further frame, with a weights animation at the frame times.  gltfpack then
packs it with ``-vp bits`` (its position quantisation, on its own grid over the mesh's
bounding box; morph target deltas are quantised too), in its default mode (quantised,
no compression extension) or ``-cc`` (EXT_meshopt_compression at its higher ratio).
``-af 0`` keeps the exporter's animation keys: with gltfpack's default resampling at
30 Hz its output of the exporter's STEP weights track showed frame t's shape at frame
t + 1 (checked on CesiumMan: 6.5e-4 max error after a one-frame shift, 4.5e-2 without),
an error of the resampling, not of the geometry coding.  The size is the output ``.glb``.

Decoding: ``gltf_unpack.mjs`` undoes the meshopt compression with meshoptimizer's
decoder, ``meshseq_converters.load`` samples the animation at ``fps`` (the exporter's frame
rate).  gltfpack merges vertices with the same attributes and reorders them, so
``positions`` matches every input vertex to the decoded vertex with the nearest
trajectory (positions at four frames) before errors are measured.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import meshseq_converters
from meshseq_format.model import MeshSequence

ROOT = Path(__file__).resolve().parent.parent.parent
GLTFPACK = ROOT / "node_modules" / ".bin" / "gltfpack"
UNPACK = Path(__file__).with_name("gltf_unpack.mjs")
MODES = ("", "-cc")


def available() -> str | None:
    """None if gltfpack, Node and meshoptimizer are installed, else why not."""
    if shutil.which("node") is None:
        return "node is not installed"
    if not GLTFPACK.exists() or not (ROOT / "node_modules" / "meshoptimizer").is_dir():
        return "npm packages gltfpack/meshoptimizer missing (run `npm ci` at the project root)"
    return None


def _run(*command: str) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"{Path(command[0]).name} failed: {(done.stderr or done.stdout).strip()}")


def encode(seq: MeshSequence, bits: int, mode: str) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        source, target = Path(tmp) / "in.glb", Path(tmp) / "out.glb"
        meshseq_converters.save(seq, source)
        _run(str(GLTFPACK), "-i", str(source), "-o", str(target), "-vp", str(bits), "-af", "0",
             *([mode] if mode else []))
        return target.read_bytes()


def decode(data: bytes, fps: float = 30.0) -> MeshSequence:
    with tempfile.TemporaryDirectory() as tmp:
        packed, plain = Path(tmp) / "packed.glb", Path(tmp) / "plain.glb"
        packed.write_bytes(data)
        _run("node", str(UNPACK), str(packed), str(plain))
        return meshseq_converters.load(plain, fps=fps)


def positions(seq: MeshSequence, bits: int, decoded: MeshSequence) -> np.ndarray:
    """The decoded frames in the input's vertex order (nearest trajectory)."""
    if decoded.n_frames != seq.n_frames:
        raise RuntimeError(f"gltfpack's output samples to {decoded.n_frames} frames, the input has {seq.n_frames}")
    frames = np.unique(np.linspace(0, seq.n_frames - 1, 4).round().astype(int))

    def key(p: np.ndarray) -> np.ndarray:
        return p[frames].transpose(1, 0, 2).reshape(p.shape[1], -1)

    _, nearest = cKDTree(key(decoded.positions)).query(key(seq.positions))
    return decoded.positions[:, nearest]
