"""Batch conversion of asset libraries: ``meshseq batch`` and :func:`batch`.

Sources are files, folders (searched recursively), glob patterns or manifests (a
``.jsonl`` file, one JSON object per line: ``{"input": PATH, ...}`` with per-asset
options).  What counts as one asset:

- every file a format of the converters' registry reads (``meshseq_converters.detect``):
  a glTF file (with its external buffers), an ``.npz``, a tar archive of OBJ frames, ...;
  hidden files and the outputs' own formats (``.msq``, ``.msq.glb``) are skipped;
- an OBJ sequence: a folder holding ``.obj`` files (its frames; sub-folders are searched
  on their own), or an ``.obj`` file named on its own (one frame);
- a point cache (a format that takes a ``base``: ``.pc2``, ``.mdd``) with its base
  mesh: the file beside it with the same stem in another format (``bend.pc2``:
  ``bend.obj``, ``bend.glb`` ...; or ``"base"`` in a manifest); that base is part of the
  asset, not an asset of its own.

Outputs mirror the input tree: each asset's path relative to the deepest folder that
holds every source, its suffix replaced by ``.msq`` or ``.msq.glb`` (two assets that
would share an output keep their whole names: ``a.glb.msq``, ``a.gltf.msq``).

``OUTDIR/meshseq-batch.jsonl`` holds one record per asset (see :func:`convert_asset`);
each finished asset's record is appended with one ``write`` and flushed to disk, and
the file is rewritten atomically (one line per asset, in output order) at the end of a
run.  A later run skips an asset whose input bytes (SHA-256), options, output path and
encoder version match its ``ok`` record and whose output file still has the recorded
SHA-256; everything else is converted again, so a killed run resumes where it stopped.
One run at a time may use an output folder (a lock file says so).

Conversions run in a process pool sized to the cores and to the memory each asset is
expected to need (:func:`estimate_memory`), through any ``concurrent.futures``
executor, or through a ``dask.distributed`` ``Client`` (the ``cluster`` extra), whose
workers read and write the same paths; only the calling process writes the manifest.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import errno
import fcntl
import glob
import hashlib
import json
import logging
import math
import multiprocessing
import os
import resource
import sys
import tarfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from meshseq_format.bytesio import write_atomically
from meshseq_format.errors import InputFormatError, InvalidOptionsError, MeshseqError
from meshseq_format.model import DEFAULT_FPS
from meshseq_format.options import EncodeOptions

MANIFEST = "meshseq-batch.jsonl"
LOCK = ".meshseq-batch.lock"
FORMATS = ("msq", "msq.glb")
MANIFEST_SUFFIX = ".jsonl"

# Memory model of one conversion (bytes; bench/batch.py prints it beside the measured
# peaks): the encoder's 1.75 kB per vertex and 62 B per vertex-frame (README, scaling),
# plus the loaded, decoded and compared float32/float64 copies, plus an idle worker.
_MEMORY_BASE = 300 << 20
_MEMORY_PER_VERTEX = 1750
_MEMORY_PER_VERTEX_FRAME = 200
_OBJ_BYTES_PER_VERTEX = 24  # a 'v x y z' line is at least this long in practice


# ---------------------------------------------------------------- options

def input_option_names() -> tuple[str, ...]:
    """The keywords some registered format's reader takes (glTF ``animation``, ``node``,
    ``space``, USD ``prim`` ...), except a point cache's ``base``, which is per asset."""
    import meshseq_converters

    return tuple(sorted({name for spec in meshseq_converters.formats() for name in spec.load_options} - {"base"}))


@dataclass(frozen=True)
class ConvertOptions:
    """How to convert one asset: the encoder's options, the output format, the frame
    rate and the readers' keywords (``inputs``: name -> value, see
    :func:`input_option_names`), each given to the assets whose format takes it.

    format: "msq" (a stream) or "msq.glb" (a ``.glb`` carrying the stream under the
        MSQ_mesh_sequence_compression extension: a glTF source's whole asset, as
        ``gltf_extension.encode_asset`` writes it, else the sequence read);
        gltf_fallback keeps its uncompressed morph targets too.
    """

    encode: EncodeOptions = field(default_factory=EncodeOptions)
    format: str = "msq"
    gltf_fallback: bool = False
    fps: float | None = None
    inputs: Mapping[str, Any] | tuple[tuple[str, Any], ...] = ()  # kept as sorted (name, value) pairs

    def __post_init__(self) -> None:
        if self.format not in FORMATS:
            raise InvalidOptionsError(f"format must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if self.gltf_fallback and self.format != "msq.glb":
            raise InvalidOptionsError("gltf_fallback applies to the msq.glb format only")
        if self.fps is not None and not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps)
                                         and self.fps > 0):
            raise InvalidOptionsError(f"fps must be a positive number, got {self.fps!r}")
        given = {k: v for k, v in dict(self.inputs).items() if v is not None}
        unknown = sorted(set(given) - set(input_option_names()))
        if unknown:
            raise InvalidOptionsError(f"no format reads option(s) {', '.join(unknown)} "
                                      f"(known: {', '.join(input_option_names())})")
        object.__setattr__(self, "inputs", tuple(sorted(given.items())))  # frozen: hashable, comparable

    def as_dict(self) -> dict[str, Any]:
        """Every option under its own name (the encoder's, the readers' and the others'), JSON-ready."""
        flat = {"format": self.format, "gltf_fallback": self.gltf_fallback, "fps": self.fps, **dict(self.inputs)}
        return json.loads(json.dumps({**dataclasses.asdict(self.encode), **flat}))

    def updated(self, overrides: Mapping[str, Any], where: str) -> ConvertOptions:
        """These options with ``overrides`` (flat names, as :meth:`as_dict`) applied;
        an unknown name raises InvalidOptionsError naming ``where``."""
        encode_fields = {f.name: f for f in dataclasses.fields(EncodeOptions)}
        own = ("format", "gltf_fallback", "fps")
        readers = input_option_names()
        unknown = sorted(set(overrides) - set(encode_fields) - set(own) - set(readers))
        if unknown:
            raise InvalidOptionsError(f"{where}: unknown option(s) {', '.join(unknown)} "
                                      f"(known: {', '.join(sorted({*encode_fields, *own, *readers}))})")
        encode = {}
        for name, value in overrides.items():
            if name in encode_fields:
                default = encode_fields[name].default
                encode[name] = tuple(value) if isinstance(default, tuple) and isinstance(value, list) else value
        inputs = {**dict(self.inputs), **{k: v for k, v in overrides.items() if k in readers}}
        try:
            return dataclasses.replace(self, encode=dataclasses.replace(self.encode, **encode), inputs=inputs,
                                       **{k: v for k, v in overrides.items() if k in own})
        except (InvalidOptionsError, TypeError, ValueError) as exc:
            raise InvalidOptionsError(f"{where}: {exc}") from None


# ---------------------------------------------------------------- assets

@dataclass(frozen=True)
class Asset:
    """One conversion: ``path`` (absolute) is what ``meshseq_converters.load`` reads
    as format ``kind``, ``files`` every file it reads (hashed together), ``output`` the
    target relative to the output folder (``/``-separated).  ``problem`` is a reason
    found while searching that makes the asset fail without being read."""

    path: str
    kind: str
    files: tuple[str, ...]
    output: str
    options: ConvertOptions
    base: str | None = None
    problem: str | None = None


@dataclass(frozen=True)
class _Found:
    path: str
    kind: str
    files: tuple[str, ...]
    anchor: str  # the folder its output path is relative to, at most
    options: ConvertOptions
    base: str | None = None
    problem: str | None = None
    output: str | None = None


def _format(path: str):
    """The registered format that reads the file ``path``, or None for a file that is
    not an input (hidden, unknown, or one of the outputs' formats)."""
    import meshseq_converters

    if os.path.basename(path).startswith("."):
        return None
    try:
        spec = meshseq_converters.detect(path)
    except (MeshseqError, OSError):
        return None
    return None if spec.name in FORMATS else spec


def _needs_base(spec) -> bool:
    return "base" in spec.load_options


def _stem(name: str, spec) -> str:
    suffix = max((s for s in spec.suffixes if name.lower().endswith(s)), key=len, default="")
    stem = name[: len(name) - len(suffix)]
    return stem[:-4] if spec.name == "obj-archive" and stem.lower().endswith(".obj") else stem


def _base_for(cache: str, spec, formats: Mapping[str, Any]) -> str | None:
    """The mesh beside a point cache with its stem (``bend.pc2``: ``bend.obj``,
    ``bend.glb`` ...; the first by name), from ``formats`` (file name: format)."""
    stem = _stem(os.path.basename(cache), spec)
    for name in sorted(formats):
        other = formats[name]
        if other is not None and not _needs_base(other) and name != os.path.basename(cache) \
                and _stem(name, other) == stem and other.name != "obj-archive":
            return os.path.join(os.path.dirname(cache), name)
    return None


def _gltf_files(path: str) -> tuple[str, ...]:
    """A glTF file and the external buffer files it names (what the importer reads)."""
    if not path.lower().endswith(".gltf"):
        return (path,)
    import urllib.parse
    try:
        with open(path, "rb") as f:
            document = json.loads(f.read())
        uris = [b.get("uri") for b in document.get("buffers", []) if isinstance(b, dict)]
    except (OSError, ValueError, AttributeError):
        return (path,)  # the importer will say what is wrong
    parent = os.path.dirname(path)
    extra = [os.path.normpath(os.path.join(parent, urllib.parse.unquote(u))) for u in uris
             if isinstance(u, str) and not u.startswith("data:")]
    return (path, *dict.fromkeys(e for e in extra if os.path.isfile(e)))


def _single(path: str, spec, options: ConvertOptions, base: str | None = None,
            output: str | None = None) -> _Found:
    """The asset of one file (a point cache with ``base``, else the mesh beside it)."""
    anchor = os.path.dirname(path)
    if spec.name == "gltf":
        return _Found(path, spec.name, _gltf_files(path), anchor, options, output=output)
    if not _needs_base(spec):
        return _Found(path, spec.name, (path,), anchor, options, output=output)
    if base is None:
        base = _base_for(path, spec, {n: _format(os.path.join(anchor, n)) for n in os.listdir(anchor)})
    if base is None:
        return _Found(path, spec.name, (path,), anchor, options, output=output,
                      problem=f"{path}: a point cache needs its base mesh: a mesh file with the same stem beside "
                              f"it ({_stem(os.path.basename(path), spec)}.obj, .glb ...), or \"base\" in a manifest")
    return _Found(path, spec.name, (path, base), anchor, options, base=base, output=output)


def _folder(directory: str, names: list[str], options: ConvertOptions) -> list[_Found]:
    """The assets among the files ``names`` of one folder (not its sub-folders): each
    file on its own, except that ``.obj`` files are the frames of one sequence, the
    folder, and a point cache's base mesh belongs to the point cache."""
    formats = {name: _format(os.path.join(directory, name)) for name in names}
    caches = {n: _base_for(os.path.join(directory, n), spec, formats) for n, spec in formats.items()
              if spec is not None and _needs_base(spec)}
    bases = {os.path.basename(b) for b in caches.values() if b}
    found = [_single(os.path.join(directory, n), spec, options, base=caches.get(n)) for n, spec in formats.items()
             if spec is not None and spec.name != "obj" and n not in bases]
    frames = [n for n, spec in formats.items() if spec is not None and spec.name == "obj" and n not in bases]
    if frames:
        mixed = sorted(b for b in bases if formats[b].name == "obj")
        problem = (f"{directory}: holds OBJ frames and point-cache base meshes ({', '.join(mixed)}); "
                   f"move them apart or name the assets in a manifest" if mixed else None)
        found.append(_Found(directory, "obj", tuple(os.path.join(directory, n) for n in frames),
                            os.path.dirname(directory), options, problem=problem))
    return found


def _search(top: str, options: ConvertOptions, skip: str) -> list[_Found]:
    found: list[_Found] = []
    for directory, subdirs, names in os.walk(top):
        subdirs[:] = sorted(d for d in subdirs if not d.startswith(".")
                            and os.path.realpath(os.path.join(directory, d)) != skip)
        files = sorted(n for n in names if os.path.isfile(os.path.join(directory, n)))
        found.extend(_folder(directory, files, options))
    return found


def _obj_folder(path: str, options: ConvertOptions, output: str | None = None) -> _Found:
    frames = tuple(os.path.join(path, n) for n in sorted(os.listdir(path))
                   if (spec := _format(os.path.join(path, n))) is not None and spec.name == "obj")
    return _Found(path, "obj", frames, os.path.dirname(path), options, output=output)


def _from_manifest(path: str, options: ConvertOptions) -> list[_Found]:
    """The assets a user's manifest lists: one JSON object per line, ``input`` (relative
    to the manifest's folder; a folder is one OBJ sequence) and optionally ``base``,
    ``output`` (relative to the output folder) and options."""
    parent = os.path.dirname(path)
    found = []
    with open(path, encoding="utf-8") as f:
        lines = f.read().splitlines()
    for number, line in enumerate(lines, 1):
        where = f"{path}:{number}"
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except ValueError as exc:
            raise InvalidOptionsError(f"{where}: not a JSON object ({exc})") from None
        if not isinstance(entry, dict) or not isinstance(entry.get("input"), str):
            raise InvalidOptionsError(f"{where}: each line must be an object with an \"input\" path")
        entry = dict(entry)
        source = os.path.abspath(os.path.join(parent, entry.pop("input")))
        base, output = entry.pop("base", None), entry.pop("output", None)
        if base is not None:
            base = os.path.abspath(os.path.join(parent, base))
        if output is not None and (not isinstance(output, str) or os.path.isabs(output)
                                   or ".." in output.replace("\\", "/").split("/")):
            raise InvalidOptionsError(f"{where}: \"output\" must be a path inside the output folder")
        asset_options = options.updated(entry, where)
        if os.path.isdir(source):
            found.append(_obj_folder(source, asset_options, output))
            continue
        spec = _format(source) if os.path.isfile(source) else None
        if spec is None:
            raise InvalidOptionsError(f"{where}: {source} is not a file or folder meshseq converts")
        if base is not None and not _needs_base(spec):
            raise InvalidOptionsError(f"{where}: \"base\" applies to point caches only")
        found.append(_single(source, spec, asset_options, base=base, output=output))
    return found


def _expand(source: str, options: ConvertOptions, skip: str) -> list[_Found]:
    if not os.path.exists(source) and glob.has_magic(source):
        matches = sorted(glob.glob(source, recursive=True))
        if not matches:
            raise InvalidOptionsError(f"{source}: no file matches this pattern")
        return [a for m in matches for a in _expand(m, options, skip)]
    path = os.path.abspath(source)
    if os.path.isdir(path):
        return _search(path, options, skip)
    if not os.path.isfile(path):
        raise FileNotFoundError(errno.ENOENT, "no such file or directory", source)
    if path.lower().endswith(MANIFEST_SUFFIX):
        return _from_manifest(path, options)
    spec = _format(path)
    if spec is None:
        raise InvalidOptionsError(f"{source}: not a file meshseq converts (see 'meshseq batch --help'), "
                                  f"nor a {MANIFEST_SUFFIX} manifest")
    return [_single(path, spec, options)]


def find_assets(sources: Sequence[str | os.PathLike], outdir: str | os.PathLike,
                options: ConvertOptions | None = None) -> list[Asset]:
    """The assets ``sources`` name (files, folders, globs, manifests), each with its
    output path under ``outdir``, in output order.  A source that does not exist,
    matches nothing or is not convertible raises; a bad asset found in a folder does
    not (it carries its ``problem``)."""
    import meshseq_converters

    options = options or ConvertOptions()
    skip = os.path.realpath(outdir)
    found: dict[str, _Found] = {}
    for source in sources:
        for item in _expand(os.fspath(source), options, skip):
            earlier = found.setdefault(item.path, item)
            if earlier is not item and earlier.options != item.options:
                raise InvalidOptionsError(f"{item.path} is listed twice with different options")
    if not found:
        raise InvalidOptionsError(f"no convertible asset in {', '.join(map(os.fspath, sources))}")
    specs = {spec.name: spec for spec in meshseq_converters.formats()}
    root = os.path.commonpath([item.anchor for item in found.values()])
    planned: dict[str, list[tuple[_Found, str]]] = {}
    for item in found.values():
        relative = os.path.relpath(item.path, root).replace(os.sep, "/")
        if relative == ".":
            relative = os.path.basename(item.path)
        folder, name = os.path.split(relative)
        suffix = "." + item.options.format
        stem = name if os.path.isdir(item.path) else _stem(name, specs[item.kind])
        target = item.output or "/".join(filter(None, (folder, stem + suffix)))
        planned.setdefault(target, []).append((item, relative + suffix))
    assets = []
    for target, items in planned.items():
        for item, whole_name in items:
            output = target if len(items) == 1 or item.output else whole_name
            assets.append(Asset(item.path, item.kind, item.files, output, item.options, item.base, item.problem))
    outputs = [a.output for a in assets]
    if len(set(outputs)) != len(outputs):
        clash = next(o for o in outputs if outputs.count(o) > 1)
        raise InvalidOptionsError(f"two assets would be written to {clash}; give them outputs in a manifest")
    return sorted(assets, key=lambda a: a.output)


# ---------------------------------------------------------------- hashing and memory

def _sha256_file(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def input_digest(asset: Asset) -> tuple[int, str]:
    """Total size and SHA-256 of an asset's input: of the file itself for a one-file
    asset, else of the ``sha256sum``-style lines ``HEX  NAME`` of its files (names
    relative to the asset's folder), sorted by name."""
    size = sum(os.path.getsize(f) for f in asset.files)
    if len(asset.files) == 1:
        return size, _sha256_file(asset.files[0])
    folder = asset.path if os.path.isdir(asset.path) else os.path.dirname(asset.path)
    names = sorted((os.path.relpath(f, folder), f) for f in asset.files)
    lines = "".join(f"{_sha256_file(f)}  {name}\n" for name, f in names)
    return size, hashlib.sha256(lines.encode("utf-8")).hexdigest()


def _npz_shape(path: str) -> tuple[int, int]:
    import zipfile

    import numpy as np
    with zipfile.ZipFile(path) as archive, archive.open("positions.npy") as member:
        version = np.lib.format.read_magic(member)
        header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape = header(member)[0]
    return int(shape[0]), int(shape[1])


def _gltf_shape(path: str, fps: float) -> tuple[int, int]:
    from meshseq_converters import gltf

    with open(path, "rb") as f:
        document, _ = gltf.parse_container(f.read(), path)
    accessors, meshes = document.get("accessors", []), document.get("meshes", [])
    vertices = sum(accessors[p["attributes"]["POSITION"]]["count"]
                   for node in document.get("nodes", []) if "mesh" in node
                   for p in meshes[node["mesh"]]["primitives"])
    ends = [accessors[s["input"]].get("max", [0])[0] for a in document.get("animations", [])
            for s in a.get("samplers", [])]
    return int(max(ends, default=0) * fps) + 1, vertices


def _obj_vertex_count(data: bytes) -> int:
    return data.count(b"\nv ") + data.startswith(b"v ")


def _archive_shape(path: str) -> tuple[int, int]:
    """Frames from how much of the archive its first frame took (as the OBJ reader
    estimates them), vertices from the first frame."""
    with open(path, "rb") as raw, tarfile.open(fileobj=raw, mode="r|*") as tar:
        for member in tar:
            name = os.path.basename(member.name)
            if member.isfile() and name.lower().endswith(".obj") and not name.startswith("."):
                handle = tar.extractfile(member)
                vertices = _obj_vertex_count(handle.read()) if handle else 0
                return math.ceil(os.fstat(raw.fileno()).st_size / max(raw.tell(), 1)), vertices
    return 1, 0


def _shape(kind: str, path: str, files: Sequence[str], fps: float) -> tuple[int, int]:
    """(frames, vertices) an asset probably holds, from headers and sizes, read cheaply
    (ValueError for a format without a reader here)."""
    if kind == "npz":
        return _npz_shape(path)
    if kind == "gltf":
        return _gltf_shape(path, fps)
    if kind in ("pc2", "mdd"):
        base = files[1]
        vertices = max(_shape(_format(base).name, base, (base,), fps)[1], 1)
        return max(os.path.getsize(path) // (12 * vertices), 1), vertices
    if kind == "obj":
        with open(files[0], "rb") as f:
            return len(files), _obj_vertex_count(f.read())
    if kind == "obj-archive":
        return _archive_shape(path)
    raise ValueError(f"no header reader for {kind}")


def estimate_memory(asset: Asset) -> int:
    """Bytes one conversion of ``asset`` is expected to need at its peak (the worker
    process included); from the input's size as if it were OBJ text when its header
    cannot be read."""
    try:
        frames, vertices = _shape(asset.kind, asset.path, asset.files, asset.options.fps or DEFAULT_FPS)
    except Exception:  # noqa: BLE001 -- a damaged input gets the fallback; its conversion says what is wrong
        size = sum(os.path.getsize(f) for f in asset.files if os.path.isfile(f))
        vertices, frames = max(size // _OBJ_BYTES_PER_VERTEX, 1), 1
    return _MEMORY_BASE + _MEMORY_PER_VERTEX * vertices + _MEMORY_PER_VERTEX_FRAME * vertices * frames


def available_memory() -> int:
    """Bytes of memory available now (MemAvailable on Linux, else physical memory)."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def usable_cores() -> int:
    """The cores this process may run on."""
    with contextlib.suppress(AttributeError):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


# ---------------------------------------------------------------- one conversion

def _reset_peak_rss() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # resets VmHWM, the peak resident set (Linux 4.0+)
        return True
    except OSError:
        return False


def _peak_rss(reset: bool) -> int:
    if reset:
        with contextlib.suppress(OSError, ValueError):
            with open("/proc/self/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # the process's whole life


def encoder_version() -> str:
    import meshseq_format as msq
    return f"meshseq {msq.__version__} (format {msq.SPEC_VERSION})"


def _plan(asset: Asset) -> dict[str, Any]:
    return {"input": asset.path, "kind": asset.kind, "base": asset.base, "output": asset.output,
            "options": asset.options.as_dict(), "encoder": encoder_version()}


def _one_line(message: str) -> str:
    return " ".join(str(message).split())


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def convert_asset(asset: Asset, outdir: str) -> dict[str, Any]:
    """Convert one asset into ``outdir`` and return its record; never raises for a
    problem with the asset (the record says ``status: "error"`` and why).

    Record: input, kind, base, output (relative to ``outdir``), options, encoder;
    input_bytes, input_sha256 (:func:`input_digest`); status "ok" or "error"; frames,
    vertices, faces, bytes, output_sha256, bpvf (of the whole output file), step,
    kg_error (percent), max_error (largest vertex distance, against the input), or
    error {kind, message}; seconds (wall time in the worker; a worker's first
    conversion includes loading the codec's compiled kernels), peak_rss_bytes (this
    conversion's peak resident memory, the worker's own included, where the system can
    reset the peak; else the process's), memory_estimate.
    """
    start = time.perf_counter()
    reset = _reset_peak_rss()
    record = _plan(asset)
    try:
        if asset.problem:
            raise InputFormatError(asset.problem)
        record["input_bytes"], record["input_sha256"] = input_digest(asset)
        record.update(_encode(asset, outdir), status="ok")
    except Exception as exc:  # noqa: BLE001 -- one bad asset must not stop a batch: it is recorded
        record.update(status="error", error={"kind": type(exc).__name__, "message": _one_line(str(exc))})
    record.update(seconds=round(time.perf_counter() - start, 4), peak_rss_bytes=_peak_rss(reset),
                  memory_estimate=estimate_memory(asset))
    return record


def _encode(asset: Asset, outdir: str) -> dict[str, Any]:
    import meshseq_converters
    from meshseq_converters import gltf_extension

    import meshseq_format as msq
    from meshseq_format.metrics import bpvf, kg_error, max_error

    options = asset.options
    takes = set(meshseq_converters.detect(asset.path).load_options)
    if asset.base is not None:  # a point cache hands its readers' options on to its base mesh's reader
        takes &= {"base", *meshseq_converters.detect(asset.base).load_options}
    given = {k: v for k, v in {**dict(options.inputs), "base": asset.base}.items() if k in takes and v is not None}
    if options.format == "msq.glb" and meshseq_converters.detect(asset.path).name == "gltf":
        if given:
            raise InvalidOptionsError(f"{', '.join(sorted(given))}: a .msq.glb from a glTF asset carries every "
                                      f"animation of the whole scene, in each mesh node's own space")
        data, seq = gltf_extension.encode_asset_and_sequence(asset.path, options.encode, fps=options.fps,
                                                             fallback=options.gltf_fallback)
    else:
        seq = meshseq_converters.load(asset.path, fps=options.fps, **given)
        if options.format == "msq.glb":
            data = gltf_extension.encode(seq, options.encode, fallback=options.gltf_fallback)
        else:
            data = msq.encode(seq, options.encode)
    stream = gltf_extension.stream(data, asset.output) if options.format == "msq.glb" else data
    decoded = msq.decode(stream)
    target = os.path.join(outdir, asset.output)
    os.makedirs(os.path.dirname(target), exist_ok=True)
    write_atomically(target, data)
    return {"frames": seq.n_frames, "vertices": seq.n_vertices, "faces": seq.n_faces, "bytes": len(data),
            "output_sha256": hashlib.sha256(data).hexdigest(),
            "bpvf": bpvf(len(data), seq.n_vertices, seq.n_frames), "step": msq.inspect(stream)["step"],
            "kg_error": _finite(kg_error(seq, decoded)), "max_error": _finite(max_error(seq, decoded))}


# ---------------------------------------------------------------- the manifest

class Manifest:
    """``OUTDIR/meshseq-batch.jsonl``: the latest record of every asset, by input path."""

    def __init__(self, outdir: str) -> None:
        self.path = os.path.join(outdir, MANIFEST)
        self.records: dict[str, dict] = {}
        with contextlib.suppress(FileNotFoundError):
            with open(self.path, "rb") as f:
                for line in f.read().split(b"\n"):
                    with contextlib.suppress(ValueError):  # a torn last line of a killed run
                        record = json.loads(line)
                        if isinstance(record, dict) and isinstance(record.get("input"), str):
                            self.records[record["input"]] = record
        self._fd: int | None = None

    def append(self, record: dict) -> None:
        """Add ``record`` with one ``write`` of a whole line, flushed to disk."""
        if self._fd is None:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        os.write(self._fd, (json.dumps(record, sort_keys=True) + "\n").encode("utf-8"))
        os.fsync(self._fd)
        self.records[record["input"]] = record

    def compact(self) -> None:
        """Rewrite the file atomically with one line per asset, in output order."""
        self.close()
        ordered = sorted(self.records.values(), key=lambda r: (r.get("output", ""), r["input"]))
        write_atomically(self.path, "".join(json.dumps(r, sort_keys=True) + "\n" for r in ordered).encode())

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def unchanged(asset: Asset, record: dict | None, outdir: str) -> bool:
    """Whether ``record`` (from an earlier run) still describes ``asset``'s output:
    converted without error, same options, output path and encoder, the same input
    bytes, and the output file still holds what was written."""
    if record is None or record.get("status") != "ok" or any(
            record.get(key) != value for key, value in _plan(asset).items()):
        return False
    target = os.path.join(outdir, asset.output)
    try:
        if (sum(os.path.getsize(f) for f in asset.files) != record.get("input_bytes")
                or os.path.getsize(target) != record.get("bytes")):
            return False
        return input_digest(asset)[1] == record.get("input_sha256") and \
            _sha256_file(target) == record.get("output_sha256")
    except OSError:
        return False


@contextlib.contextmanager
def _locked(outdir: str):
    path = os.path.join(outdir, LOCK)
    with open(path, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BlockingIOError(errno.EAGAIN, "another meshseq batch is using this output folder",
                                  path) from None
        yield


# ---------------------------------------------------------------- running

class Progress(Protocol):
    """What a caller of :func:`batch` is told as it goes."""

    def planned(self, total: int, unchanged: int) -> None:
        """``total`` assets, of which ``unchanged`` are skipped."""

    def finished(self, record: dict) -> None:
        """An asset's conversion ended (``record`` is in the manifest)."""


Run = Callable[[list[Asset], str, Callable[[dict], None]], None]


def _run_serial(assets: list[Asset], outdir: str, done: Callable[[dict], None]) -> None:
    for asset in assets:
        done(convert_asset(asset, outdir))


def _failed(asset: Asset, kind: str, message: str) -> dict:
    """The record of an asset whose conversion did not return."""
    record = _plan(asset)
    record.update(status="error", error={"kind": kind, "message": message}, seconds=None,
                  peak_rss_bytes=None, memory_estimate=estimate_memory(asset))
    with contextlib.suppress(OSError, MeshseqError):
        record["input_bytes"], record["input_sha256"] = input_digest(asset)
    return record


def _admit(pending: list[Asset], running: list[Asset], estimates: dict[str, int], workers: int,
           memory: int, suspects: dict[str, int]) -> list[Asset]:
    """The pending assets to start now, in order: while fewer than ``workers`` run and
    the estimates stay within ``memory``; the first always when nothing runs (so an
    asset larger than ``memory`` runs alone), and a suspect only alone."""
    if any(a.output in suspects for a in running):
        return []
    chosen: list[Asset] = []
    for asset in pending:
        if len(running) + len(chosen) >= workers:
            break
        if not running and not chosen:
            chosen.append(asset)
            if asset.output in suspects:
                break
        elif (asset.output not in suspects
              and sum(estimates[a.output] for a in running + chosen) + estimates[asset.output] <= memory):
            chosen.append(asset)
    return chosen


@contextlib.contextmanager
def _spawnable_main() -> Iterator[None]:
    """While it lasts, a main module whose ``__file__`` is no file (a script read from
    stdin has ``"<stdin>"``) has none: a spawned worker runs the main module's file
    again, and could not (each would die).  The workers need nothing of it: they run
    this module's ``convert_asset``."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if path is None or os.path.isfile(path):
        yield
        return
    del main.__file__
    try:
        yield
    finally:
        main.__file__ = path


def run_pool(assets: list[Asset], outdir: str, done: Callable[[dict], None], *, workers: int,
             memory: int) -> None:
    """Convert ``assets`` in at most ``workers`` processes at once, largest first,
    starting one only while the memory estimates of those running stay within
    ``memory`` (an asset larger than that runs alone).  When a worker process dies,
    the assets that were running are tried again, each alone; one whose worker dies
    under it twice, the second time alone, is recorded as ``WorkerDied``.  Workers
    are spawned: a script that calls this (or ``batch``) needs the
    ``if __name__ == "__main__":`` guard, or each worker runs it again."""
    with _spawnable_main():
        _run_pool(assets, outdir, done, workers, memory)


def _run_pool(assets: list[Asset], outdir: str, done: Callable[[dict], None], workers: int, memory: int) -> None:
    estimates = {a.output: estimate_memory(a) for a in assets}
    pending = sorted(assets, key=lambda a: -estimates[a.output])
    deaths: dict[str, int] = {}
    context = multiprocessing.get_context("spawn")
    while pending:
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            running: dict[cf.Future, Asset] = {}
            lost: list[Asset] = []
            broken = False
            while (pending or running) and not lost and not broken:
                for asset in _admit(pending, list(running.values()), estimates, workers, memory, deaths):
                    try:
                        future = pool.submit(convert_asset, asset, outdir)
                    except cf.process.BrokenProcessPool:  # a worker died since the last wait
                        broken = True
                        break
                    pending.remove(asset)
                    running[future] = asset
                finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                if broken or any(isinstance(f.exception(), cf.process.BrokenProcessPool) for f in finished):
                    cf.wait(running)  # a broken pool fails every future it still holds
                    finished = set(running)
                for future in sorted(finished, key=lambda f: running[f].output):
                    asset = running.pop(future)
                    if isinstance(future.exception(), cf.process.BrokenProcessPool):
                        lost.append(asset)
                    else:
                        done(future.result())
        for asset in lost:
            deaths[asset.output] = deaths.get(asset.output, 0) + 1
            if len(lost) == 1 and deaths[asset.output] >= 2:
                done(_failed(asset, "WorkerDied", "the worker process converting it died (out of memory? killed?)"))
            else:
                pending.insert(0, asset)


def run_executor(executor: Any, assets: list[Asset], outdir: str, done: Callable[[dict], None]) -> None:
    """Submit every asset to ``executor``: a ``concurrent.futures.Executor`` or a
    ``dask.distributed.Client``.  With Dask, largest first; if every worker declares a
    ``MEMORY`` resource (``dask worker --resources MEMORY=BYTES``), each task asks for
    its memory estimate (at most the largest worker's), so that the scheduler does not
    put more on a worker than it has.  A task whose future fails (Dask gives up on a
    task after its workers died ``distributed.scheduler.allowed-failures`` times) is
    recorded with that error."""
    if _is_dask_client(executor):
        from distributed import as_completed

        capacity = _memory_resource(executor)
        futures = {}
        for asset in assets:
            estimate = estimate_memory(asset)
            extra = {"resources": {"MEMORY": min(estimate, capacity)}} if capacity else {}
            futures[executor.submit(convert_asset, asset, outdir, pure=False, priority=estimate, **extra)] = asset
        completed: Iterable = as_completed(futures)
    else:
        futures = {executor.submit(convert_asset, asset, outdir): asset for asset in assets}
        completed = cf.as_completed(futures)
    for future in completed:
        try:
            record = future.result()
        except Exception as exc:  # noqa: BLE001 -- the executor's failure, recorded for that asset
            record = _failed(futures[future], type(exc).__name__, _one_line(str(exc)))
        done(record)


def _is_dask_client(executor: Any) -> bool:
    return type(executor).__module__.startswith("distributed") and hasattr(executor, "scheduler_info")


def _memory_resource(client: Any) -> int | None:
    workers = client.scheduler_info().get("workers", {}).values()
    amounts = [w.get("resources", {}).get("MEMORY") for w in workers]
    return int(max(amounts)) if amounts and all(amounts) else None


def batch(sources: Sequence[str | os.PathLike], outdir: str | os.PathLike,
          options: ConvertOptions | EncodeOptions | None = None, executor: Any = None, *,
          jobs: int | None = None, memory: int | None = None, progress: Progress | None = None) -> list[dict]:
    """Convert every asset of ``sources`` into ``outdir`` (created if missing); the
    records of this run's assets, in output order (an unchanged asset's is its earlier
    record, with ``"skipped": True``).  Failed assets have ``status: "error"``.

    executor: a ``concurrent.futures.Executor`` or ``dask.distributed.Client`` to run
        the conversions on (its workers must see ``sources`` and ``outdir`` at the same
        paths; conversions in threads of one process share its peak memory); default a
        process pool of ``jobs`` processes (default: the usable cores; 1 converts in
        this process) that keeps the memory estimates of the
        assets it runs at once within ``memory`` bytes (default: 80 % of what is
        available now).
    """
    if isinstance(options, EncodeOptions):
        options = ConvertOptions(encode=options)
    outdir = os.path.abspath(outdir)
    os.makedirs(outdir, exist_ok=True)
    assets = find_assets(sources, outdir, options)
    with _locked(outdir):
        manifest = Manifest(outdir)
        todo, results = [], {}
        for asset in assets:
            if unchanged(asset, manifest.records.get(asset.path), outdir):
                results[asset.path] = {**manifest.records[asset.path], "skipped": True}
            else:
                todo.append(asset)
        if progress is not None:
            progress.planned(len(assets), len(results))

        def done(record: dict) -> None:
            manifest.append(record)
            results[record["input"]] = record
            if progress is not None:
                progress.finished(record)

        try:
            if not todo:
                pass
            elif executor is not None:
                run_executor(executor, todo, outdir, done)
            elif (jobs or usable_cores()) == 1 or len(todo) == 1:
                _run_serial(todo, outdir, done)
            else:
                run_pool(todo, outdir, done, workers=min(jobs or usable_cores(), len(todo)),
                         memory=memory or int(0.8 * available_memory()))
        finally:
            if todo:
                manifest.compact()
            manifest.close()
    return [results[a.path] for a in assets]


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, local_workers: int | None = None):
    """A ``dask.distributed.Client`` of the scheduler at ``scheduler``, or of a new
    ``LocalCluster`` of ``local_workers`` one-thread worker processes, each with an
    equal share of the available memory (as its limit and as its MEMORY resource)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        from meshseq_format.errors import UnavailableError
        raise UnavailableError("running on Dask needs the 'cluster' extra: pip install 'meshseq[cluster]'") \
            from None
    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    share = int(0.8 * available_memory() / local_workers)
    with LocalCluster(n_workers=local_workers, threads_per_worker=1, processes=True, memory_limit=share,
                      resources={"MEMORY": share}, dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


# ---------------------------------------------------------------- summaries

def summary(records: Sequence[dict], seconds: float | None = None) -> dict[str, Any]:
    """Counts and totals of a run's records."""
    ok = [r for r in records if r["status"] == "ok"]
    return {"assets": len(records), "converted": sum(1 for r in ok if not r.get("skipped")),
            "unchanged": sum(1 for r in ok if r.get("skipped")),
            "failed": len(records) - len(ok),
            "input_bytes": sum(r.get("input_bytes") or 0 for r in records),
            "output_bytes": sum(r.get("bytes") or 0 for r in ok),
            "seconds": seconds}


def _mib(value: int | None) -> str:
    return f"{value / 2**20:.1f}" if value else "-"


def table(records: Sequence[dict]) -> str:
    """A text table of the records: one row per asset, then failures with their errors."""
    rows = [("status", "output", "frames x vertices", "in MiB", "out MiB", "bpvf", "KG %", "s", "peak MiB")]
    for r in records:
        status = "skipped" if r.get("skipped") else r["status"]
        if r["status"] == "ok":
            kg = r.get("kg_error")
            rows.append((status, r["output"], f"{r['frames']:,} x {r['vertices']:,}", _mib(r.get("input_bytes")),
                         _mib(r["bytes"]), f"{r['bpvf']:.3f}", "inf" if kg is None else f"{kg:.4f}",
                         f"{r['seconds']:.2f}", _mib(r.get("peak_rss_bytes"))))
        else:
            rows.append((status, r["output"], "", _mib(r.get("input_bytes")), "", "", "", "", ""))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) if i < 3 else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths)))
             .rstrip() for row in rows]
    lines += [f"{r['output']}: {r['error']['kind']}: {r['error']['message']}"
              for r in records if r["status"] != "ok"]
    return "\n".join(lines)


def summary_line(totals: dict[str, Any]) -> str:
    """The totals of :func:`summary` in one line."""
    seconds = f"; {totals['seconds']:.1f} s" if totals.get("seconds") is not None else ""
    return (f"{totals['assets']} assets: {totals['converted']} converted, {totals['unchanged']} unchanged, "
            f"{totals['failed']} failed; {_mib(totals['input_bytes'])} MiB in, {_mib(totals['output_bytes'])} "
            f"MiB out{seconds}")


class ProgressLines:
    """:class:`Progress` as one line per finished asset on ``stream`` (for logs)."""

    def __init__(self, stream: Any) -> None:
        self.stream, self.done, self.todo = stream, 0, 0

    def planned(self, total: int, unchanged: int) -> None:
        self.todo = total - unchanged
        print(f"meshseq batch: {total} assets, {unchanged} unchanged, {self.todo} to convert",
              file=self.stream, flush=True)

    def finished(self, record: dict) -> None:
        self.done += 1
        print(f"meshseq batch: [{self.done}/{self.todo}] {describe(record)}", file=self.stream, flush=True)

    def close(self) -> None:
        pass


class ProgressBar:
    """:class:`Progress` as one tqdm bar on stderr: assets done of all, bytes read and
    written, and the input rate; failures are printed above it."""

    def __init__(self) -> None:
        self.bar: Any = None
        self.started = time.perf_counter()
        self.read = self.written = 0

    def planned(self, total: int, unchanged: int) -> None:
        from tqdm import tqdm
        self.bar = tqdm(total=total, initial=unchanged, desc="batch", unit="asset", file=sys.stderr,
                        dynamic_ncols=True)

    def finished(self, record: dict) -> None:
        self.read += record.get("input_bytes") or 0
        self.written += record.get("bytes") or 0
        if record["status"] != "ok":
            self.bar.write(f"meshseq batch: {describe(record)}", file=sys.stderr)
        rate = self.read / max(time.perf_counter() - self.started, 1e-9)
        self.bar.set_postfix_str(f"in {_mib(self.read)} MiB, out {_mib(self.written)} MiB, "
                                 f"{_mib(int(rate))} MiB/s", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def describe(record: dict) -> str:
    """One line about a finished asset."""
    if record["status"] != "ok":
        return f"failed {record['output']}: {record['error']['kind']}: {record['error']['message']}"
    return (f"ok {record['output']}: {record['bytes']:,} bytes, {record['bpvf']:.3f} bpvf, "
            f"{record['seconds']:.1f} s")

