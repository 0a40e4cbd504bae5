"""Interchange formats <-> ``MeshSequence``.

``load`` and ``save`` pick the converter by file type: a suffix in ``_READERS`` /
``_WRITERS``, and OBJ sequences also for directories (and, when reading, glob
patterns).  A converter module provides ``load(path, *, fps, progress)`` and/or
``save(seq, path, *, progress)``; a new format registers its suffixes in the tables.
Point caches (``.pc2``, ``.mdd``) carry no faces: their readers also take the base
mesh, which ``load`` reads from the ``base`` path first.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable

from meshseq_format.errors import InputFormatError, InvalidOptionsError, InvalidSequenceError
from meshseq_format.limits import Limits
from meshseq_format.model import MeshSequence

from . import gltf, npz, obj, pointcache

Progress = obj.Progress

_READERS: dict[str, Callable[..., MeshSequence]] = {
    ".npz": npz.load,
    ".obj": obj.load,
    ".gltf": gltf.load,
    ".glb": gltf.load,
    ".pc2": pointcache.load_pc2,
    ".mdd": pointcache.load_mdd,
    **dict.fromkeys(obj.ARCHIVE_SUFFIXES, obj.load),
}
_WRITERS: dict[str, Callable[..., None]] = {
    ".npz": npz.save,
    ".obj": obj.save,
    ".gltf": gltf.save,
    ".glb": gltf.save,
    ".pc2": pointcache.save_pc2,
    ".mdd": pointcache.save_mdd,
}
_POINT_CACHE_READERS = (pointcache.load_pc2, pointcache.load_mdd)
POINT_CACHE_SUFFIXES = (".pc2", ".mdd")


def load(path: str | os.PathLike, *, fps: float | None = None, progress: Progress | None = None,
         base: str | os.PathLike | MeshSequence | None = None, animation: str | int | None = None,
         node: str | None = None, space: str | None = None, limits: Limits | None = None,
         resource_root: str | os.PathLike | None = None) -> MeshSequence:
    """Read a mesh sequence from ``path``.

    fps: frame rate of the result; for formats that carry one it replaces the file's
        (for PC2, whose frame numbers count scene frames, the scene's frame rate).
    progress: ``progress(done, total)`` is called as frames are read; where the count
        is not known in advance (compressed archives) ``total`` is an estimate that
        may change from call to call, and the last call is ``(T, T)``.
    base: for a point cache (required there, refused elsewhere), the mesh it was baked
        from: a ``MeshSequence`` or a file this function reads (OBJ, glTF, ...); its
        faces and sub-meshes are used, its vertex count must equal the cache's.
    animation, node, space, resource_root: glTF options (see ``converters.gltf.load``),
        for a glTF input or a glTF base mesh; refused for other files.
    limits: the resource policy every reader obeys (``meshseq_format.limits``; default
        ``DEFAULT_LIMITS``).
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
    gltf_options = {key: value for key, value in (("animation", animation), ("node", node), ("space", space),
                                                  ("resource_root", resource_root)) if value is not None}
    if reader in _POINT_CACHE_READERS:
        if base is None:
            raise InvalidOptionsError(f"{source}: a point cache has no faces; give the mesh it was baked "
                                      f"from as its base (an OBJ or glTF file)")
        if isinstance(base, MeshSequence):
            base_seq, label = base, base.name
        else:
            label = os.fspath(base)
            base_seq = load(label, limits=limits, **gltf_options)
        return reader(source, base=base_seq, base_label=label, fps=fps, progress=progress, limits=limits)
    if base is not None:
        raise InvalidOptionsError(f"{source}: a base mesh applies to point caches (.pc2, .mdd) only")
    if gltf_options and reader is not gltf.load:
        raise InvalidOptionsError(f"{source}: glTF option(s) {', '.join(gltf_options)} apply to glTF input only")
    return reader(source, fps=fps, progress=progress, limits=limits, **gltf_options)


def save(seq: MeshSequence, path: str | os.PathLike, *, progress: Progress | None = None) -> None:
    """Write ``seq`` to ``path``: ``.npz``, a ``.pc2``/``.mdd`` point cache (positions
    only), or an OBJ sequence for a directory (an existing one, a path ending in ``/``
    or one without a suffix) or ``.obj`` pattern.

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
