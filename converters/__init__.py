"""Interchange formats <-> ``MeshSequence``.

``load`` and ``save`` pick the converter by file type: a suffix in ``_READERS`` /
``_WRITERS``, and OBJ sequences also for directories (and, when reading, glob
patterns).  A converter module provides ``load(path, *, fps, progress)`` and/or
``save(seq, path, *, progress)``; a new format registers its suffixes in the tables.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

from meshseq_format.errors import InputFormatError, InvalidSequenceError
from meshseq_format.model import MeshSequence

from . import gltf, npz, obj

Progress = obj.Progress

_READERS: dict[str, Callable[..., MeshSequence]] = {
    ".npz": npz.load,
    ".obj": obj.load,
    ".gltf": gltf.load,
    ".glb": gltf.load,
    **dict.fromkeys(obj.ARCHIVE_SUFFIXES, obj.load),
}
_WRITERS: dict[str, Callable[..., None]] = {
    ".npz": npz.save,
    ".obj": obj.save,
    ".gltf": gltf.save,
    ".glb": gltf.save,
}


def load(path: str | os.PathLike, *, fps: float | None = None,
         progress: Progress | None = None) -> MeshSequence:
    """Read a mesh sequence from ``path``.

    fps: frame rate of the result; for formats that carry one it replaces the file's.
    progress: ``progress(done, total)`` is called as frames are read; where the count
        is not known in advance (compressed archives) ``total`` is an estimate that
        may change from call to call, and the last call is ``(T, T)``.
    """
    source = os.fspath(path)
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise InvalidSequenceError(f"fps must be a positive number, got {fps}")
    if os.path.isdir(source) or (not os.path.exists(source) and obj.is_glob(source)):
        reader = obj.load
    elif not os.path.exists(source):
        raise InputFormatError(f"{source}: no such file or directory")
    else:
        reader = _lookup(_READERS, source, "read")
    return reader(source, fps=fps, progress=progress)


def save(seq: MeshSequence, path: str | os.PathLike, *, progress: Progress | None = None) -> None:
    """Write ``seq`` to ``path``: ``.npz``, or an OBJ sequence for a directory (an
    existing one, a path ending in ``/`` or one without a suffix) or ``.obj`` pattern.

    progress: ``progress(done, total)`` is called as frames are written.
    """
    target = os.fspath(path)
    if obj.is_directory_target(target):
        writer = obj.save
    else:
        writer = _lookup(_WRITERS, target, "write")
    writer(seq, target, progress=progress)


def _lookup(table: dict[str, Callable], path: str, verb: str) -> Callable:
    name = os.path.basename(path).lower()
    for suffix in sorted(table, key=len, reverse=True):
        if name.endswith(suffix):
            return table[suffix]
    raise InputFormatError(f"{path}: cannot {verb} this file type (known: {', '.join(table)}, "
                           f"or a directory of .obj files)")
