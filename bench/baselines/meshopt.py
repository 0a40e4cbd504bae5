"""meshoptimizer's vertex codec (npm ``meshoptimizer``, run by Node through ``meshopt.mjs``).

Vertices are meshseq's grid coordinates as three uint32 per vertex (12 bytes, the
codec wants multiples of 4), offset by their minimum so they are non-negative:

- ``positions``: every frame's coordinates, one ``encodeVertexBuffer`` call per frame;
- ``deltas``: frame 0's coordinates, then each frame's difference to the previous one,
  zig-zag mapped (0, -1, 1, ... -> 0, 1, 2, ...) so small motions give small bytes;
- ``zstd=True``: the whole stream once more through zstandard level 19, as a glTF
  user's transport compression would.

The faces go through ``encodeIndexBuffer``.  meshoptimizer's filters (octahedral,
quaternion, exponent) map floats to its own quantisation; the input here is already on
meshseq's integer grid, so none applies.  Needs ``node`` and ``npm ci``.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.errors import EncodingError
from meshseq_format.model import MeshSequence

from .common import grid_positions, read_header, write_header

SCRIPT = Path(__file__).with_name("meshopt.mjs")
MODES = ("positions", "deltas")


def available() -> str | None:
    """None if Node and the npm package are installed, else why not."""
    if shutil.which("node") is None:
        return "node is not installed"
    if not (SCRIPT.parent.parent.parent / "node_modules" / "meshoptimizer").is_dir():
        return "npm package meshoptimizer missing (run `npm ci` at the project root)"
    return None


def _node(mode: str, data: bytes, *counts: int) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        source, target = Path(tmp) / "in", Path(tmp) / "out"
        source.write_bytes(data)
        done = subprocess.run(["node", str(SCRIPT), mode, str(source), str(target), *map(str, counts)],
                              capture_output=True, text=True)
        if done.returncode:
            raise RuntimeError(f"meshopt.mjs {mode} failed: {done.stderr.strip()}")
        return target.read_bytes()


def _zigzag(x: np.ndarray) -> np.ndarray:
    return np.where(x >= 0, 2 * x, -2 * x - 1)


def _unzigzag(z: np.ndarray) -> np.ndarray:
    return np.where(z & 1, -((z + 1) >> 1), z >> 1)


def _zstd(compress: bool, data: bytes) -> bytes:
    import zstandard

    if compress:
        return zstandard.ZstdCompressor(level=19).compress(data)
    return zstandard.ZstdDecompressor().decompress(data)


def encode(seq: MeshSequence, bits: int, mode: str, zstd: bool = False) -> bytes:
    grid, q = grid_positions(seq, bits)
    low = q.min(axis=(0, 1))
    values = q - low
    if mode == "deltas":
        values = np.concatenate([values[:1], _zigzag(np.diff(q, axis=0))])
    if values.max(initial=0) >= 1 << 32:
        raise EncodingError("grid coordinates exceed uint32; use fewer bits")
    w = ByteWriter()
    write_header(w, seq, grid)
    w.u8(MODES.index(mode))
    for value in low:
        w.svarint(int(value))
    indices = _node("encode-indices", seq.faces.astype(np.uint32).tobytes(), 3 * seq.n_faces)
    w.varuint(len(indices))
    w.raw(indices)
    w.raw(_node("encode-vertices", values.astype(np.uint32).tobytes(), seq.n_vertices, 12, seq.n_frames))
    return _zstd(True, w.getvalue()) if zstd else w.getvalue()


def decode(data: bytes, zstd: bool = False) -> MeshSequence:
    r = ByteReader(_zstd(False, data) if zstd else data, "meshopt stream")
    n_frames, n_vertices, n_faces, grid = read_header(r)
    mode = MODES[r.u8()]
    low = np.array([r.svarint() for _ in range(3)], dtype=np.int64)
    faces = np.frombuffer(_node("decode-indices", bytes(r.take(r.varuint())), 3 * n_faces), np.uint32)
    raw = _node("decode-vertices", bytes(r.take(r.remaining)), n_vertices, 12, n_frames)
    values = np.frombuffer(raw, np.uint32).reshape(n_frames, n_vertices, 3).astype(np.int64)
    if mode == "deltas":
        values[1:] = _unzigzag(values[1:])
        values[0] += low
        q = np.cumsum(values, axis=0)
    else:
        q = values + low
    return MeshSequence(grid.dequantize(q), faces.reshape(-1, 3).astype(np.int64))
