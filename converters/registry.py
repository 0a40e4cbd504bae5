"""The registry of file formats behind ``meshseq_converters.load`` and ``save``.

Each format module registers one ``FormatSpec`` per format beside its reader and
writer (``register(FormatSpec(...))`` at the end of the module); nothing else needs
to know the format exists.  Which format reads a path:

1. an existing file: the first format whose ``sniff`` recognises its content, asking
   the most recently registered format first (a format that refines another, such as
   a ``.glb`` carrying the meshseq extension, registers after it); else the format
   with the longest matching suffix;
2. anything else (a directory, a glob pattern): the first format whose
   ``claims_source`` accepts the path;
3. a list of several paths (one sequence, e.g. what a shell makes of ``frames/*.obj``):
   the format all of them are, which must have ``several_files``; its reader gets the
   list, in order.

Which format writes a path (``writer``): ``format=NAME`` when given; else the first format whose
``claims_target`` accepts the path (a directory target), else the longest matching
suffix.  An unknown type is an ``InputFormatError``.

A reader is called as ``load(path, *, fps, progress, **options)`` and a writer as
``save(seq, path, *, progress, **options)``; ``options`` are the keywords the caller
gave that are not None, and each must be listed in the spec's ``load_options`` /
``save_options`` (anything else is an ``InvalidOptionsError`` naming the format).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import BinaryIO

from meshseq_format.errors import InputFormatError, InvalidOptionsError, InvalidSequenceError
from meshseq_format.model import MeshSequence, Progress

__all__ = ["FormatSpec", "register", "formats", "detect", "writer", "load", "save"]


@dataclass(frozen=True)
class FormatSpec:
    """One file format: how to recognise it and how to read and/or write it.

    name: short unique name ("npz", "obj", "glb", "msq", ...), used in messages and
        by ``save(..., format=name)``.
    suffixes: lower-case file-name endings with their dot (".npz", ".tar.gz").
    load: ``load(path, *, fps, progress, **options) -> MeshSequence``, or None.
    save: ``save(seq, path, *, progress, **options)``, or None.
    sniff: ``sniff(file) -> bool``: whether an open binary file (at offset 0) holds
        this format; it reads only what it needs.  None: suffix only.
    claims_source / claims_target: whether the format reads / writes a path that is
        not one existing file (a directory, a glob pattern).
    load_options / save_options: the extra keywords ``load`` / ``save`` accept.
    several_files: ``load`` also takes a list of files, one frame each, in order.
    """

    name: str
    suffixes: tuple[str, ...]
    load: Callable[..., MeshSequence] | None = None
    save: Callable[..., None] | None = None
    sniff: Callable[[BinaryIO], bool] | None = None
    claims_source: Callable[[str], bool] | None = None
    claims_target: Callable[[str], bool] | None = None
    load_options: tuple[str, ...] = ()
    save_options: tuple[str, ...] = ()
    several_files: bool = False


_FORMATS: list[FormatSpec] = []


def register(spec: FormatSpec) -> FormatSpec:
    """Add ``spec`` (a name already registered is replaced); returns it."""
    _FORMATS[:] = [f for f in _FORMATS if f.name != spec.name]
    _FORMATS.append(spec)
    return spec


def formats() -> tuple[FormatSpec, ...]:
    """Every registered format, in registration order."""
    return tuple(_FORMATS)


def detect(path: str | os.PathLike) -> FormatSpec:
    """The format that reads ``path`` (see the module docstring)."""
    source = os.fspath(path)
    if os.path.isfile(source):
        with open(source, "rb") as file:
            for spec in reversed(_FORMATS):
                if spec.load is not None and spec.sniff is not None:
                    file.seek(0)
                    if spec.sniff(file):
                        return spec
        return _by_suffix(source, [f for f in _FORMATS if f.load is not None], "read")
    for spec in reversed(_FORMATS):
        if spec.load is not None and spec.claims_source is not None and spec.claims_source(source):
            return spec
    if not os.path.exists(source):
        raise InputFormatError(f"{source}: no such file or directory")
    if not os.path.isdir(source):
        raise InputFormatError(f"{source}: not a regular file (a FIFO, device or socket); refused")
    raise InputFormatError(f"{source}: cannot read this kind of path")


def load(path: str | os.PathLike | Sequence[str | os.PathLike], *, fps: float | None = None,
         progress: Progress | None = None, **options) -> MeshSequence:
    """Read a mesh sequence from ``path`` (or a list of paths: one sequence, in order) in
    whatever registered format it is.

    fps: frame rate of the result; for formats that carry one it replaces the file's.
    progress: ``progress(done, total)`` is called as frames are read; where the count
        is not known in advance (archives) ``total`` is None until the last call,
        which is ``(T, T)``.
    options: the format's own keywords (e.g. glTF ``animation``, ``node``, ``space``,
        ``resource_root``; a point cache's ``base`` mesh); None values count as not given.
        Every built-in reader takes ``limits``, the resource policy it obeys
        (``meshseq_format.limits``; default ``DEFAULT_LIMITS``).
    """
    if fps is not None and not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise InvalidSequenceError(f"fps must be a positive number, got {fps}")
    if isinstance(path, (list, tuple)):
        if not path:
            raise InputFormatError("no input given")
        if len(path) > 1:
            sources = [os.fspath(p) for p in path]
            specs = [detect(s) for s in sources]
            names = sorted({spec.name for spec in specs})
            if len(names) > 1 or not specs[0].several_files:
                several = [spec.name for spec in _FORMATS if spec.several_files]
                raise InputFormatError(f"{sources[0]} ... ({len(sources)} inputs, {', '.join(names)}): several "
                                       f"inputs make one sequence only as {' or '.join(several)} frames, one "
                                       f"file per frame")
            given = _given(options, specs[0].load_options, sources[0], f"{specs[0].name} input")
            return specs[0].load(sources, fps=fps, progress=progress, **given)
        path = path[0]
    source = os.fspath(path)
    spec = detect(source)
    given = _given(options, spec.load_options, source, f"{spec.name} input")
    return spec.load(source, fps=fps, progress=progress, **given)


def save(seq: MeshSequence, path: str | os.PathLike, *, format: str | None = None,
         progress: Progress | None = None, **options) -> None:
    """Write ``seq`` to ``path`` in the format its name says (or ``format``).

    progress: ``progress(done, total)`` is called as frames are written.
    options: the format's own keywords (e.g. ``.msq``'s ``options``, an
        ``EncodeOptions``); None values count as not given.
    """
    target = os.fspath(path)
    spec = writer(target, format)
    given = _given(options, spec.save_options, target, f"{spec.name} output")
    spec.save(seq, target, progress=progress, **given)


def writer(path: str | os.PathLike, format: str | None = None) -> FormatSpec:
    """The format that ``save`` writes ``path`` in (``format`` names one)."""
    target = os.fspath(path)
    writers = [f for f in _FORMATS if f.save is not None]
    if format is not None:
        named = [f for f in writers if f.name == format]
        if not named:
            raise InvalidOptionsError(f"no format {format!r} to write (known: {', '.join(f.name for f in writers)})")
        return named[0]
    claimed = [f for f in reversed(writers) if f.claims_target is not None and f.claims_target(target)]
    return claimed[0] if claimed else _by_suffix(target, writers, "write")


def _given(options: dict, accepted: tuple[str, ...], path: str, what: str) -> dict:
    given = {key: value for key, value in options.items() if value is not None}
    unknown = [key for key in given if key not in accepted]
    if unknown:
        takes = f"it takes {', '.join(accepted)}" if accepted else "it takes none"
        raise InvalidOptionsError(f"{path}: option(s) {', '.join(unknown)} do not apply to {what} ({takes})")
    return given


def _by_suffix(path: str, specs: list[FormatSpec], verb: str) -> FormatSpec:
    name = os.path.basename(path.rstrip("/" + os.sep)).lower()
    best = max(((len(s), spec) for spec in specs for s in spec.suffixes if name.endswith(s)),
               key=lambda pair: pair[0], default=None)
    if best is None:
        known = ", ".join(s for spec in specs for s in spec.suffixes)
        paths = [spec.name for spec in specs if spec.claims_source or spec.claims_target]
        also = f", or a directory or pattern of {' / '.join(paths)} files" if paths else ""
        raise InputFormatError(f"{path}: cannot {verb} this file type (known: {known}{also})")
    return best[1]
