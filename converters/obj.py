"""OBJ sequences: one Wavefront ``.obj`` file per frame.

Reading (``load``) takes a directory of ``.obj`` files, a glob pattern, a single
``.obj`` file (one frame) or a tar archive of ``.obj`` files (``.tar``, ``.tar.gz``,
``.tgz``, ``.tar.xz``, ``.txz``, ``.tar.bz2``, ``.tbz2``).  Only files named ``*.obj``
(any case) are frames; hidden files (``.name``) are skipped.  Frames are ordered by
natural name order (``2.obj`` before ``10.obj``).  Archives are read in one pass,
in stream order, and sorted afterwards.

Per file only ``v`` and ``f`` lines count; everything else (``vt``, ``vn``, ``o``,
``g``, ``usemtl``, ``l``, comments ...) is ignored.

* ``v x y z [w | r g b]``: the first three numbers; vertices keep the file's order,
  nothing is welded or dropped (unreferenced vertices stay).
* ``f`` corners ``a``, ``a/t``, ``a/t/n`` or ``a//n``: only the position index ``a``
  counts; negative ``a`` is relative (``-1`` is the latest vertex defined above the
  line).  A polygon ``a b c d ...`` is fan-triangulated: ``(a,b,c), (a,c,d), ...``.
* Frame 0 gives the faces; every other frame must have the same vertex count and
  the same triangles, else ``InputFormatError`` names that frame's file.

Writing (``save``) produces one file per frame: ``v`` lines with ``%.9g`` (reads back
to the identical float32) and 1-based ``f a b c`` lines, same vertex and face order.
The target is a directory (``out/``: files ``frame_0000.obj`` ...), a pattern whose one
run of ``#`` is the zero-padded frame number (``out/name_####.obj``), or, for a
one-frame sequence, a plain ``.obj`` file.  A path without a suffix counts as a
directory.  Output does not overwrite unless ``overwrite=True`` (``meshseq --force``):
nothing is written if a file of the pattern already exists (for a directory target:
any ``.obj`` file in it, since the directory is read back whole); with it, those files
are replaced, and the ones the sequence does not rewrite are removed.  Frames are
written to a staging directory beside the target and appear only when all of them are
complete (a new or empty directory appears whole, by one rename; see ``save``).
"""

from __future__ import annotations

import glob
import lzma
import os
import posixpath
import re
import tarfile
import zlib
from collections.abc import Iterator, Sequence
from typing import BinaryIO
from dataclasses import dataclass

import numpy as np

from meshseq_format.bytesio import open_regular_file, read_file, unfinished_writes, write_files_atomically
from meshseq_format.errors import InputFormatError, InvalidSequenceError, quoted
from meshseq_format.limits import DEFAULT_LIMITS, Limits
from meshseq_format.model import DEFAULT_FPS, MeshSequence, Progress

from .registry import FormatSpec, register

ARCHIVE_SUFFIXES = (".tar", ".tar.gz", ".tgz", ".tar.xz", ".txz", ".tar.bz2", ".tbz2")
DEFAULT_PATTERN = "frame_####.obj"


_NEWLINE, _SPACE, _TAB, _MINUS = 10, 32, 9, ord("-")
_SLASH_PART = re.compile(rb"/\S*")
_COMMENT = re.compile(rb"#[^\n]*")
_LEADING_BLANKS = re.compile(rb"(?m)^[ \t]+")
_DIGITS = re.compile(r"(\d+)")


def load(path: str | os.PathLike | Sequence[str | os.PathLike], *, fps: float | None = None,
         progress: Progress | None = None, limits: Limits | None = None) -> MeshSequence:
    """Read an OBJ sequence (directory, glob pattern, ``.obj`` file or tar archive, or a
    list of ``.obj`` files: one frame each, in the list's order).

    fps: frame rate of the result (OBJ carries no timing; default 30).
    progress: called as ``progress(done, total)`` after each frame; for archives
        ``total`` is None (the frames are counted as the archive is read) until the
        last call, ``(T, T)``.
    limits: the resource policy (``meshseq_format.limits``): the bytes read (for an
        archive: every member's expanded size, checked from its header before it is
        inflated), the members and the frames x vertices.
    """
    limits = limits or DEFAULT_LIMITS
    if isinstance(path, (list, tuple)):
        listed = [os.fspath(p) for p in path]
        source, found = listed[0], _listed_files(listed, limits)
    else:
        source = os.fspath(path)
        found = _frame_files(source, limits)
    frames: dict[str, _Frame] = {}     # by member name: a later member of the same name replaces it
    links: dict[str, str] = {}         # symbolic links, resolved when the archive has been read
    reference: _Frame | None = None
    reported: tuple[int, int | None] = (0, 0)
    for key, label, data, total in found:
        frames.pop(key, None)
        links.pop(key, None)
        if isinstance(data, _Link):
            if data.hard:
                frames[key] = _linked_frame(frames, data.target, label)
            else:
                links[key] = data.target
        else:
            frame = _scan(data, label)
            if reference is None:
                reference = frame
                frame.faces = _faces(frame)
            elif _same_face_text(frame, reference):
                frame.faces = reference.faces
            else:
                frame.faces = _faces(frame)
            if frame is not reference:
                frame.release_text()
            frames[key] = frame
            limits.check_sequence(len(frames) + len(links), len(frame.vertices), source)
        reported = (len(frames) + len(links), total)
        if progress is not None:
            progress(*reported)
    for key in links:
        frames[key] = _linked_frame(frames, _follow(links, key, source), f"{source} (member {key})")
    if not frames:
        if is_glob(source) and not os.path.exists(source) and not glob.glob(source, recursive=True):
            raise InputFormatError(f"{source}: no file matches this pattern")
        raise InputFormatError(f"{source}: no .obj files found")
    if progress is not None and reported != (len(frames), len(frames)):
        progress(len(frames), len(frames))
    ordered = [frames[key] for key in sorted(frames, key=_natural_key)]
    _check_consistent(ordered)
    try:
        return MeshSequence(np.stack([f.vertices for f in ordered]), ordered[0].faces,
                            fps=DEFAULT_FPS if fps is None else fps, name=_sequence_name(source))
    except InvalidSequenceError as err:
        raise InputFormatError(f"{source}: {err}") from err


def save(seq: MeshSequence, path: str | os.PathLike, *, overwrite: bool = False,
         progress: Progress | None = None) -> None:
    """Write ``seq`` as one ``.obj`` file per frame (see the module docstring for
    the accepted targets); ``progress(done, total)`` is called after each frame.

    overwrite: replace the files in the way (see the module docstring) instead of
        refusing; those of them the sequence does not rewrite are removed once every
        new frame is written, so that the target reads back as ``seq``.

    The frames are written by ``meshseq_format.bytesio.write_files_atomically``: a new
    or empty target directory (also a pattern's) appears complete or not at all, even
    under ``kill -9``; into a directory that holds other files the frames are moved by a
    journal once all are written, which the next write there completes if a kill
    interrupted it (and until then ``load`` refuses the directory).
    """
    target = os.fspath(path)
    directory, names, existing = _output_names(target, seq.n_frames)
    if existing and not overwrite:
        raise InputFormatError(f"{path}: {os.path.join(directory, existing[0])} already exists "
                               f"({len(existing)} file(s) in the way); OBJ output never overwrites unless "
                               f"told to (overwrite=True, meshseq --force)")
    faces_text = (("f %d %d %d\n" * seq.n_faces) % tuple((seq.faces + 1).ravel().tolist())).encode("ascii")
    vertex_format = "v %.9g %.9g %.9g\n" * seq.n_vertices

    def frames() -> Iterator[tuple[str, bytes]]:
        for t, name in enumerate(names):
            yield name, (vertex_format % tuple(seq.positions[t].ravel().tolist())).encode("ascii") + faces_text
            if progress is not None:
                progress(t + 1, seq.n_frames)

    write_files_atomically(directory, frames(), remove=existing)


def is_directory_target(path: str) -> bool:
    """Whether ``save`` treats ``path`` as a directory: an existing one, a path ending
    in a separator, or one without a suffix."""
    return path.endswith(("/", os.sep)) or os.path.isdir(path) or not os.path.splitext(path)[1]


def is_glob(path: str) -> bool:
    """Whether ``path`` is a glob pattern (contains ``*``, ``?`` or ``[``)."""
    return glob.has_magic(path)


# ---------------------------------------------------------------- finding the frames

@dataclass(frozen=True)
class _Link:
    """An archive member that is a link to the member named ``target`` (a normalised name)."""

    target: str
    hard: bool


def _linked_frame(frames: dict[str, _Frame], target: str, label: str) -> _Frame:
    if target not in frames:
        raise InputFormatError(f"{label}: links to {target!r}, which is not an .obj frame of the archive "
                               f"(before it, for a hard link)")
    return frames[target]


def _follow(links: dict[str, str], key: str, source: str) -> str:
    """The member a chain of symbolic links starting at ``key`` ends at."""
    target, seen = links[key], {key}
    while target in links:
        if target in seen:
            raise InputFormatError(f"{source} (member {key}): symbolic links form a loop")
        seen.add(target)
        target = links[target]
    return target


def _frame_files(source: str, limits: Limits) -> Iterator[tuple[str, str, bytes | _Link, int | None]]:
    """(sort key, label for messages, file bytes or link, frame count or None if not
    known yet) per frame."""
    if not os.path.isfile(source):
        _refuse_unfinished_writes(source if os.path.isdir(source) else os.path.dirname(source), source)
    if os.path.isdir(source):
        # a frame name that is not a regular file (a FIFO, a device) is refused when read, not skipped
        files = [(entry.name, entry.path) for entry in os.scandir(source)
                 if not entry.is_dir() and _is_frame_name(entry.name)]
    elif os.path.isfile(source):
        if source.lower().endswith(ARCHIVE_SUFFIXES):
            yield from _archive_members(source, limits)
            return
        files = [(os.path.basename(source), source)]
    elif is_glob(source):
        files = [(p, p) for p in glob.glob(source, recursive=True)
                 if not os.path.isdir(p) and _is_frame_name(os.path.basename(p))]
    else:
        raise InputFormatError(f"{source}: no such file or directory")
    yield from _read_files(files, limits)


def _refuse_unfinished_writes(folder: str, source: str) -> None:
    """Refuse frames in a folder that a killed write left half-moved (its journal's moves
    not all done: ``meshseq_format.bytesio.unfinished_writes``)."""
    unfinished = unfinished_writes(folder or ".")
    if unfinished:
        raise InputFormatError(f"{source}: a write into this folder stopped half-way, its frames partly moved in "
                               f"({os.path.basename(unfinished[0])} holds the rest); the next meshseq output into "
                               f"the folder completes it")


def _listed_files(paths: list[str], limits: Limits) -> Iterator[tuple[str, str, bytes, int]]:
    """The frames of a list of ``.obj`` files, keyed so that they keep the list's order."""
    for folder in sorted({os.path.dirname(p) for p in paths}):
        _refuse_unfinished_writes(folder, paths[0])
    for path in paths:
        if not (os.path.isfile(path) and _is_frame_name(os.path.basename(path))):
            raise InputFormatError(f"{path}: several inputs are the frames of one OBJ sequence, and this is "
                                   f"not an .obj file")
    yield from _read_files([(f"{i:012d}", path) for i, path in enumerate(paths)], limits)


def _read_files(files: list[tuple[str, str]], limits: Limits) -> Iterator[tuple[str, str, bytes, int]]:
    """Each file's bytes (regular files only), all of them within ``limits.max_input_bytes``."""
    limits.check_members(len(files), files[0][1] if files else "")
    remaining = limits.max_input_bytes
    for key, file in files:
        data = read_file(file, remaining, file)
        remaining -= len(data)
        yield key, file, data, len(files)


def _archive_members(archive: str, limits: Limits) -> Iterator[tuple[str, str, bytes | _Link, None]]:
    """Frames of a tar archive, read strictly in stream order (seeking back in a
    compressed archive would decompress it again).  Each member's header is checked
    before its data is inflated: the archive's expanded size (skipped members included)
    and its member count are bounded by ``limits``.  Links between members are kept as
    ``_Link``; a link to a path outside the archive is refused.  The frame count is not
    known until the end (None)."""
    try:
        with open_regular_file(archive) as raw:
            with tarfile.open(fileobj=_EndGuard(raw), mode="r|*") as tar:
                for index, member in enumerate(tar):
                    label = f"{archive} (member {member.name})"
                    limits.check_members(index + 1, archive)
                    limits.check_input(member.offset_data + member.size, f"{archive}: expanded up to member "
                                                                         f"{member.name}")
                    name = posixpath.normpath(member.name)
                    if not _is_frame_name(posixpath.basename(name)):
                        continue
                    if member.issym() or member.islnk():
                        data: bytes | _Link = _Link(_link_target(member, name, label), member.islnk())
                    elif member.isfile():
                        handle = tar.extractfile(member)
                        data = handle.read(member.size) if handle is not None else b""
                    else:
                        continue
                    yield name, label, data, None
    except (tarfile.TarError, lzma.LZMAError, zlib.error, EOFError, OSError) as err:
        raise InputFormatError(f"{archive}: cannot read the archive ({err})") from err


class _EndGuard:
    """The archive's file for tarfile's stream mode, refusing (``EOFError``) to be read on
    and on past its end: tarfile skips a member (or an extended header) by reading its
    declared size in 10 KiB blocks whether or not any bytes are left, so a 1 KB file whose
    header announces 8 GiB (or 2^63 bytes, in base 256) would take seconds (or forever).
    A well-formed archive is never read past its end."""

    _EMPTY_READS = 8

    def __init__(self, file: BinaryIO) -> None:
        self._file = file
        self._empty_reads = 0

    def read(self, size: int = -1) -> bytes:
        data = self._file.read(size)
        if not data and size:
            self._empty_reads += 1
            if self._empty_reads > self._EMPTY_READS:
                raise EOFError("it ends inside a member or header that its header says is longer")
        return data


def _link_target(member: tarfile.TarInfo, name: str, label: str) -> str:
    """The normalised member name a link member points at, which must lie inside the archive
    (a symbolic link is relative to its own directory, a hard link to the archive's root)."""
    target = member.linkname
    if not member.islnk():
        target = posixpath.join(posixpath.dirname(name), target)
    target = posixpath.normpath(target)
    if posixpath.isabs(member.linkname) or target == ".." or target.startswith("../"):
        raise InputFormatError(f"{label}: links to {member.linkname!r}, outside the archive; refused")
    return target


def _is_frame_name(name: str) -> bool:
    return name.lower().endswith(".obj") and not name.startswith(".")


def _natural_key(name: str) -> tuple:
    """Sort key: digit runs compare as numbers (``frame_2`` before ``frame_10``)."""
    parts = _DIGITS.split(name)
    return tuple(int(p) if i % 2 else p for i, p in enumerate(parts)), name


def _sequence_name(source: str) -> str:
    """``samba.obj.tar.xz`` -> ``samba``, ``frames/`` -> ``frames``, ``a/*.obj`` -> ``a``."""
    trimmed = source.rstrip("/" + os.sep)
    if os.path.isdir(trimmed):
        return os.path.basename(os.path.abspath(trimmed))
    if not os.path.exists(source) and is_glob(source):
        return os.path.basename(os.path.dirname(os.path.abspath(source)))
    name = os.path.basename(trimmed)
    for suffix in ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    return name[:-4] if name.lower().endswith(".obj") else name


# ---------------------------------------------------------------- parsing one file

@dataclass(eq=False)
class _Frame:
    """One parsed file: its vertices, and its face lines until the faces are known."""

    label: str
    vertices: np.ndarray          # (V, 3) float32
    face_text: bytes              # payload of the f lines, '/t/n' parts removed
    face_lines: np.ndarray        # 1-based line number of each f line
    vertices_before: np.ndarray   # v lines above each f line (for negative indices)
    faces: np.ndarray | None = None

    def release_text(self) -> None:
        self.face_text = b""
        self.face_lines = self.vertices_before = np.zeros(0, np.int64)


def _scan(data: bytes, label: str) -> _Frame:
    """Split a file into its v and f lines and read the vertices."""
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    if data[:1] in (b" ", b"\t") or b"\n " in data or b"\n\t" in data:
        data = _LEADING_BLANKS.sub(b"", data)
    if not data.endswith(b"\n"):
        data += b"\n"
    buf = np.frombuffer(data + b"\n", dtype=np.uint8)   # one spare byte past the last line
    ends = np.flatnonzero(buf[:-1] == _NEWLINE)
    starts = np.concatenate(([0], ends[:-1] + 1))
    first, second = buf[starts], buf[starts + 1]
    blank = (second == _SPACE) | (second == _TAB)
    is_v = blank & (first == ord("v"))
    is_f = blank & (first == ord("f"))
    v_rows = np.flatnonzero(is_v)
    f_rows = np.flatnonzero(is_f)
    vertices = _vertices(_payload(data, starts, ends, v_rows), v_rows + 1, label)
    face_text = _payload(data, starts, ends, f_rows)
    if b"/" in face_text:
        face_text = _SLASH_PART.sub(b"", face_text)
    vertices_before = np.cumsum(is_v)[f_rows]
    return _Frame(label, vertices, face_text, f_rows + 1, vertices_before)


def _payload(data: bytes, starts: np.ndarray, ends: np.ndarray, rows: np.ndarray) -> bytes:
    """The chosen lines without their one-letter keyword, each ending in a newline,
    with trailing comments removed."""
    if len(rows) == 0:
        return b""
    breaks = np.flatnonzero(np.diff(rows) != 1)
    run_first = np.concatenate(([rows[0]], rows[breaks + 1]))
    run_last = np.concatenate((rows[breaks], [rows[-1]]))
    text = bytearray(b"".join(data[s:e] for s, e in zip(starts[run_first].tolist(),
                                                        (ends[run_last] + 1).tolist())))
    lengths = ends[rows] + 1 - starts[rows]
    text_view = np.frombuffer(text, dtype=np.uint8)
    text_view[np.cumsum(lengths) - lengths] = _SPACE   # blank out the keyword letter
    text = bytes(text)
    return _COMMENT.sub(b"", text) if b"#" in text else text


def _tokens_per_line(text: bytes, n_lines: int) -> tuple[np.ndarray, np.ndarray]:
    """Number of whitespace-separated tokens on each line (every line ends in a
    newline), and a mask of the characters that start a token."""
    chars = np.frombuffer(text, dtype=np.uint8)
    space = chars <= _SPACE
    start = ~space
    start[1:] &= space[:-1]
    line_starts = np.concatenate(([0], np.flatnonzero(chars == _NEWLINE)[:-1] + 1))
    return np.add.reduceat(start, line_starts[:n_lines], dtype=np.int64), start


def _vertices(text: bytes, line_numbers: np.ndarray, label: str) -> np.ndarray:
    n = len(line_numbers)
    if n == 0:
        raise InputFormatError(f"{label}: no vertices ('v' lines)")
    counts, _ = _tokens_per_line(text, n)
    try:
        values = np.fromstring(text, dtype=np.float64, sep=" ")
    except ValueError:
        values = None
    if values is None or values.size != counts.sum() or (counts < 3).any():
        row = _first_bad_vertex_line(text)
        line = "v " + text.split(b"\n")[row].decode("utf-8", "replace").strip()
        raise InputFormatError(f"{label}, line {line_numbers[row]}: cannot read three coordinates from "
                               f"{quoted(line, 80)}")
    if (counts == 3).all():
        xyz = values.reshape(n, 3)
    else:
        xyz = values[(np.cumsum(counts) - counts)[:, None] + np.arange(3)]
    with np.errstate(over="ignore"):   # beyond float32: refused just below
        xyz = xyz.astype(np.float32)
    finite = np.isfinite(xyz).all(axis=1)
    if not finite.all():
        row = int(np.argmin(finite))
        raise InputFormatError(f"{label}, line {line_numbers[row]}: vertex is not finite in float32")
    return xyz


def _first_bad_vertex_line(text: bytes) -> int:
    for row, line in enumerate(text.split(b"\n")[:-1]):
        try:
            if not 3 <= np.fromstring(line, dtype=np.float64, sep=" ").size == len(line.split()):
                return row
        except ValueError:
            return row
    return 0


def _faces(frame: _Frame) -> np.ndarray:
    """Triangles (0-based) of a frame's f lines, polygons fan-triangulated."""
    n_lines = len(frame.face_lines)
    if n_lines == 0:
        return np.zeros((0, 3), dtype=np.int64)
    text = frame.face_text
    counts, token_start = _tokens_per_line(text, n_lines)
    chars = np.frombuffer(text, dtype=np.uint8)
    allowed = (chars <= _SPACE) | ((chars >= ord("0")) & (chars <= ord("9"))) | (token_start & (chars == _MINUS))
    if not allowed.all():
        raise _face_error(frame, int(np.searchsorted(np.flatnonzero(chars == _NEWLINE), np.argmin(allowed))),
                          "cannot read the face's vertex indices")
    try:
        values = np.fromstring(text, dtype=np.int64, sep=" ")
    except ValueError:
        values = None
    if values is None or values.size != counts.sum():
        raise _face_error(frame, _first_bad_face_line(text), "cannot read the face's vertex indices")
    if (counts < 3).any():
        raise _face_error(frame, int(np.argmax(counts < 3)), "a face needs at least 3 vertices")
    n_vertices = len(frame.vertices)
    index = np.where(values < 0, np.repeat(frame.vertices_before, counts) + values, values - 1)
    bad = (values == 0) | (index < 0) | (index >= n_vertices)
    if bad.any():
        k = int(np.argmax(bad))
        row = int(np.searchsorted(np.cumsum(counts), k, side="right"))
        token = text.split()[k].decode("ascii")   # as written: int64 parsing clamps huge numbers
        raise _face_error(frame, row, f"vertex index {token} does not name one of the {n_vertices} vertices")
    if (counts == 3).all():
        return index.reshape(-1, 3)
    n_tri = counts - 2
    line_start = np.cumsum(counts) - counts
    base = np.repeat(line_start, n_tri)
    j = np.arange(n_tri.sum()) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    return np.stack((index[base], index[base + j], index[base + j + 1]), axis=1)


def _face_error(frame: _Frame, row: int, problem: str) -> InputFormatError:
    return InputFormatError(f"{frame.label}, line {frame.face_lines[row]}: {problem}")


def _first_bad_face_line(text: bytes) -> int:
    for row, line in enumerate(text.split(b"\n")[:-1]):
        try:
            [int(x) for x in line.split()]
        except ValueError:
            return row
    return 0


def _same_face_text(frame: _Frame, reference: _Frame) -> bool:
    """Whether two files' f lines certainly give the same triangles."""
    return frame.face_text == reference.face_text and (
        b"-" not in frame.face_text or np.array_equal(frame.vertices_before, reference.vertices_before))


def _check_consistent(frames: list[_Frame]) -> None:
    first = frames[0]
    for t, frame in enumerate(frames[1:], start=1):
        if len(frame.vertices) != len(first.vertices):
            raise InputFormatError(f"{frame.label}: frame {t} has {len(frame.vertices)} vertices, "
                                   f"frame 0 ({first.label}) has {len(first.vertices)}")
        if frame.faces is first.faces or np.array_equal(frame.faces, first.faces):
            continue
        if len(frame.faces) != len(first.faces):
            raise InputFormatError(f"{frame.label}: frame {t} has {len(frame.faces)} triangles, "
                                   f"frame 0 ({first.label}) has {len(first.faces)}")
        k = int(np.argmax((frame.faces != first.faces).any(axis=1)))
        raise InputFormatError(
            f"{frame.label}: frame {t} has different faces from frame 0 ({first.label}): triangle {k} is "
            f"{' '.join(map(str, frame.faces[k] + 1))}, in frame 0 {' '.join(map(str, first.faces[k] + 1))}")


# ---------------------------------------------------------------- output names

def _output_names(target: str, n_frames: int) -> tuple[str, list[str], list[str]]:
    """The directory, the file names that ``save`` writes, and the files in the way."""
    if is_directory_target(target):
        directory, pattern = target, DEFAULT_PATTERN
        taken = re.compile(r"[^.].*\.obj", re.IGNORECASE)   # the directory is read back whole
    else:
        directory, pattern = os.path.split(target)
        taken = None
    directory = directory or "."
    match = re.fullmatch(r"([^#]*)(#+)([^#]*\.obj)", pattern, re.IGNORECASE)
    if match:
        prefix, hashes, suffix = match.groups()
        width = max(len(hashes), len(str(n_frames - 1)))
        names = [f"{prefix}{t:0{width}d}{suffix}" for t in range(n_frames)]
        taken = taken or re.compile(re.escape(prefix) + r"\d+" + re.escape(suffix))
    elif "#" in pattern:
        raise InputFormatError(f"{target}: a file pattern needs one run of '#' for the frame number "
                               f"and must end in .obj")
    elif n_frames == 1:
        names, taken = [pattern], re.compile(re.escape(pattern))
    else:
        raise InputFormatError(f"{target}: {n_frames} frames need a directory ('out/') or a pattern "
                               f"with '#' for the frame number ('out/frame_####.obj')")
    existing = sorted(n for n in os.listdir(directory) if taken.fullmatch(n)) if os.path.isdir(directory) else []
    return directory, names, existing


def _is_source(path: str) -> bool:
    return os.path.isdir(path) or (not os.path.exists(path) and is_glob(path))


register(FormatSpec("obj", (".obj",), load=load, save=save, claims_source=_is_source,
                    claims_target=is_directory_target, load_options=("limits",), save_options=("overwrite",),
                    several_files=True))
register(FormatSpec("obj-archive", ARCHIVE_SUFFIXES, load=load, load_options=("limits",)))
