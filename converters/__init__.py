"""Interchange formats <-> ``MeshSequence`` (installed as ``meshseq_converters``).

``load(path, **options)`` and ``save(seq, path, **options)`` know every format the
project reads or writes, each registered beside its reader and writer (see
``registry``): ``.npz`` (``npz``), OBJ frames as a file, directory, glob pattern or tar
archive (``obj``), glTF ``.glb``/``.gltf`` (``gltf``), PC2/MDD point caches
(``pointcache``), USD ``.usd``/``.usda``/``.usdc``/``.usdz`` (``usd``), the ``.msq``
stream (``msq``) and a ``.glb`` carrying one under the ``MSQ_mesh_sequence_compression``
extension (``gltf_extension``).  A new format is a
module that ends with ``register(FormatSpec(...))`` and is imported here.
"""

from __future__ import annotations

from . import gltf, gltf_extension, msq, npz, obj, pointcache, usd  # noqa: F401  (each registers its formats)
from .registry import FormatSpec, detect, formats, load, register, save, writer

POINT_CACHE_SUFFIXES = pointcache.SUFFIXES

__all__ = ["FormatSpec", "register", "formats", "detect", "writer", "load", "save", "POINT_CACHE_SUFFIXES"]
