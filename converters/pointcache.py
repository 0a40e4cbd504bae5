"""Point caches: PC2 (Blender, 3ds Max) and MDD (LightWave, Blender, Maya).

A point cache stores only the moving points, one float32 ``x y z`` per point per
frame, in the vertex order of the mesh it was baked from; the faces come from that
*base mesh* (``MeshSequence`` or any file ``meshseq_converters.load`` reads: OBJ, glTF, ...),
whose vertex count must equal the cache's point count.  The base's own positions are
not used; its faces and sub-meshes are.

PC2, little-endian: a 32-byte header ``char[12] "POINTCACHE2\\0"``, ``int32 version``
(1), ``int32 numPoints``, ``float32 startFrame``, ``float32 sampleRate``, ``int32
numSamples``, then ``numSamples * numPoints`` points.  ``startFrame`` and ``sampleRate``
count scene frames; the file holds no frame rate, so ``fps`` (default 30) says what a
scene frame is: sample i lies at ``(startFrame + i * sampleRate) / fps`` seconds.
(Blender's Mesh Cache modifier, in its default FRAME time mode, shows sample f at scene
frame f whatever these two fields say; checked with Blender 3.4.1.)  Written with
``sampleRate`` 1 and ``startFrame`` the first frame's time times ``fps``.

MDD, big-endian: ``int32 frameCount``, ``int32 pointCount``, ``float32 times[frameCount]``
(seconds), then ``frameCount`` frames of points.  A file holding exactly one block of
points more than that (an uncounted leading "rest frame") is read without it.
(Blender's exporter writes a rest frame only when asked, off by default, and counts it
in ``frameCount``: it is read as the first frame.)  Times that are ``i / f`` for a
frame rate ``f`` (to float32 precision) give ``fps = f``, other increasing times are
kept as the sequence's times; times that do not increase (some exporters write zeros)
are ignored.  ``fps``, when given, replaces the file's timing.  Written without a rest
frame, times ``float32``.

Coordinates are stored as they are, with no axis swap (Blender's MDD exporter and
importer swap none either; checked with Blender 3.4.1).  Writing goes through a
temporary file that replaces the target only when complete.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np

from meshseq_format.bytesio import write_atomically
from meshseq_format.errors import InputFormatError, InvalidOptionsError, InvalidSequenceError
from meshseq_format.model import DEFAULT_FPS, MeshSequence, Progress

from . import registry
from .registry import FormatSpec, register

SUFFIXES = (".pc2", ".mdd")
PC2_SIGNATURE = b"POINTCACHE2\0"
PC2_VERSION = 1
_PC2_HEADER = struct.Struct("<12siiffi")
_MDD_HEADER = struct.Struct(">ii")


# ---------------------------------------------------------------- PC2

def load_pc2(path: str | os.PathLike, *, base: MeshSequence, base_label: str = "",
             fps: float | None = None, progress: Progress | None = None) -> MeshSequence:
    """Read a PC2 cache onto ``base`` (its faces and sub-meshes); see the module docstring."""
    source = os.fspath(path)
    data = _read(source)
    if len(data) < _PC2_HEADER.size:
        raise InputFormatError(f"{source}: truncated PC2 header ({len(data)} of {_PC2_HEADER.size} bytes)")
    signature, version, points, start, rate, samples = _PC2_HEADER.unpack_from(data)
    if signature != PC2_SIGNATURE:
        raise InputFormatError(f"{source}: not a PC2 file (signature {signature!r}, "
                               f"expected {PC2_SIGNATURE!r})")
    if version != PC2_VERSION:
        raise InputFormatError(f"{source}: PC2 version {version}, only version {PC2_VERSION} is known")
    if not (math.isfinite(start) and math.isfinite(rate) and rate > 0):
        raise InputFormatError(f"{source}: PC2 startFrame {start} / sampleRate {rate} must be finite, "
                               f"sampleRate positive")
    positions = _points(data, _PC2_HEADER.size, samples, points, "<f4", source, "samples")
    scene_fps = DEFAULT_FPS if fps is None else fps
    times = None if start == 0 else (start + rate * np.arange(samples)) / scene_fps
    return _on_base(positions, base, base_label, source, scene_fps / rate, times, progress)


def save_pc2(seq: MeshSequence, path: str | os.PathLike, *, progress: Progress | None = None) -> None:
    """Write ``seq``'s positions as a PC2 cache (faces are not stored)."""
    start = float(seq.frame_times()[0] * seq.fps)
    header = _PC2_HEADER.pack(PC2_SIGNATURE, PC2_VERSION, seq.n_vertices, start, 1.0, seq.n_frames)
    _write(path, header, seq, "<f4", progress)


# ---------------------------------------------------------------- MDD

def load_mdd(path: str | os.PathLike, *, base: MeshSequence, base_label: str = "",
             fps: float | None = None, progress: Progress | None = None) -> MeshSequence:
    """Read an MDD cache onto ``base`` (its faces and sub-meshes); see the module docstring."""
    source = os.fspath(path)
    data = _read(source)
    if len(data) < _MDD_HEADER.size:
        raise InputFormatError(f"{source}: truncated MDD header ({len(data)} of {_MDD_HEADER.size} bytes)")
    frames, points = _MDD_HEADER.unpack_from(data)
    if frames < 1 or points < 1:
        raise InputFormatError(f"{source}: MDD header says {frames} frames of {points} points")
    times_end = _MDD_HEADER.size + 4 * frames
    if len(data) < times_end:
        raise InputFormatError(f"{source}: truncated MDD: {frames} frame times need {4 * frames} bytes, "
                               f"{len(data) - _MDD_HEADER.size} follow the header")
    times = np.frombuffer(data, ">f4", frames, _MDD_HEADER.size).astype(np.float32)
    offset = times_end
    if len(data) - times_end == 12 * points * (frames + 1):
        offset += 12 * points          # an uncounted leading rest frame
    positions = _points(data, offset, frames, points, ">f4", source, "frames")
    if fps is not None:
        rate, seq_times = fps, None
    else:
        rate, seq_times = _mdd_timing(times)
    return _on_base(positions, base, base_label, source, rate, seq_times, progress)


def save_mdd(seq: MeshSequence, path: str | os.PathLike, *, progress: Progress | None = None) -> None:
    """Write ``seq``'s positions and frame times as an MDD cache (faces are not stored)."""
    header = _MDD_HEADER.pack(seq.n_frames, seq.n_vertices)
    times = seq.frame_times().astype(">f4").tobytes()
    _write(path, header + times, seq, ">f4", progress)


def _mdd_timing(times: np.ndarray) -> tuple[float, np.ndarray | None]:
    """(fps, explicit times or None) from an MDD's float32 frame times."""
    if len(times) == 1:
        return DEFAULT_FPS, (times.astype(np.float64) if math.isfinite(times[0]) and times[0] != 0 else None)
    if not (np.isfinite(times).all() and (np.diff(times) > 0).all()):
        return DEFAULT_FPS, None
    guess = 1.0 / float(np.diff(times.astype(np.float64)).mean())
    for fps in (round(guess, 3), guess):
        if np.array_equal((np.arange(len(times)) / fps).astype(np.float32), times):
            return fps, None
    return (len(times) - 1) / float(times[-1] - times[0]), times.astype(np.float64)


# ---------------------------------------------------------------- shared

def _read(source: str) -> bytes:
    try:
        return Path(source).read_bytes()
    except FileNotFoundError as err:
        raise InputFormatError(f"{source}: no such file") from err
    except OSError as err:
        raise InputFormatError(f"{source}: cannot read ({err.strerror or err})") from err


def _points(data: bytes, offset: int, frames: int, points: int, dtype: str, source: str,
            unit: str) -> np.ndarray:
    """(frames, points, 3) float32 from ``data[offset:]``, which must hold exactly that."""
    if frames < 1 or points < 1:
        raise InputFormatError(f"{source}: header says {frames} {unit} of {points} points")
    need = 12 * frames * points
    have = len(data) - offset
    if have != need:
        problem = "truncated" if have < need else f"{have - need} bytes too long"
        raise InputFormatError(f"{source}: {problem}: the header's {frames} {unit} x {points} points "
                               f"need {need} bytes of points, the file has {have}")
    return np.frombuffer(data, dtype, 3 * frames * points, offset).astype(np.float32).reshape(frames, points, 3)


def _on_base(positions: np.ndarray, base: MeshSequence, base_label: str, source: str, fps: float,
             times: np.ndarray | None, progress: Progress | None) -> MeshSequence:
    points = positions.shape[1]
    if points != base.n_vertices:
        raise InputFormatError(f"{source}: the cache has {points} points but the base mesh "
                               f"{base_label or base.name or '(given)'} has {base.n_vertices} vertices")
    try:
        seq = MeshSequence(positions, base.faces, fps=fps, times=times, name=Path(source).stem,
                           submeshes=base.submeshes)
    except InvalidSequenceError as err:
        raise InputFormatError(f"{source}: {err}") from err
    if progress is not None:
        progress(seq.n_frames, seq.n_frames)
    return seq


def _write(path: str | os.PathLike, header: bytes, seq: MeshSequence, dtype: str,
           progress: Progress | None) -> None:
    write_atomically(path, header + seq.positions.astype(dtype).tobytes())
    if progress is not None:
        progress(seq.n_frames, seq.n_frames)


# ---------------------------------------------------------------- registry

_BASE_OPTIONS = ("animation", "node", "space")


def _on_base_file(reader: Callable[..., MeshSequence]) -> Callable[..., MeshSequence]:
    """``reader`` for the registry: ``base`` is a ``MeshSequence`` or a file that
    ``meshseq_converters.load`` reads, with the glTF options (for a glTF base)."""

    def load(path: str, *, base: str | os.PathLike | MeshSequence | None = None, fps: float | None = None,
             progress: Progress | None = None, **base_options) -> MeshSequence:
        if base is None:
            raise InvalidOptionsError(f"{path}: a point cache has no faces; give the mesh it was baked "
                                      f"from as its base (an OBJ or glTF file)")
        if isinstance(base, MeshSequence):
            base_seq, label = base, base.name
        else:
            label = os.fspath(base)
            base_seq = registry.load(label, **base_options)
        return reader(path, base=base_seq, base_label=label, fps=fps, progress=progress)

    return load


def _is_pc2(file: BinaryIO) -> bool:
    return file.read(len(PC2_SIGNATURE)) == PC2_SIGNATURE


register(FormatSpec("pc2", (".pc2",), load=_on_base_file(load_pc2), save=save_pc2, sniff=_is_pc2,
                    load_options=("base", *_BASE_OPTIONS)))
register(FormatSpec("mdd", (".mdd",), load=_on_base_file(load_mdd), save=save_mdd,
                    load_options=("base", *_BASE_OPTIONS)))
