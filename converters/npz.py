"""NumPy ``.npz`` archives: ``positions`` (T, V, 3), ``faces`` (F, 3) and optional
``fps`` (scalar), ``times`` (T,) and ``name`` (string).

Reading needs no pickle.  Writing stores the same keys (``times`` only when the
sequence has them; sub-meshes are not stored), uncompressed, through a temporary
file that replaces the target only when complete.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from pathlib import Path
from typing import BinaryIO

import numpy as np

from meshseq_format.bytesio import open_regular_file, write_atomically
from meshseq_format.errors import InputFormatError, InvalidSequenceError
from meshseq_format.limits import DEFAULT_LIMITS, Limits
from meshseq_format.model import MeshSequence, Progress

from .registry import FormatSpec, register

REQUIRED_KEYS = ("positions", "faces")


def load(path: str | os.PathLike, *, fps: float | None = None,
         progress: Progress | None = None, limits: Limits | None = None) -> MeshSequence:
    """Read an ``.npz`` sequence.  ``fps``, when given, replaces the file's own frame
    rate; without either the rate is the model's default (30).  The name defaults to
    the file's stem.  Each array's header (dtype, shape) is checked against ``limits``
    and against the member's size before the member is decompressed, and decompression
    stops at the bytes the header announces."""
    source = os.fspath(path)
    limits = limits or DEFAULT_LIMITS
    try:
        with open_regular_file(source) as raw, zipfile.ZipFile(raw) as archive:
            members = {name[:-4]: info for info in archive.infolist()
                       if (name := info.filename).endswith(".npy")}
            limits.check_members(len(archive.infolist()), source)
            missing = [key for key in REQUIRED_KEYS if key not in members]
            if missing:
                raise InputFormatError(f"{source}: missing key(s) {', '.join(missing)} "
                                       f"(found: {', '.join(members) or 'none'})")
            reader = _MemberReader(archive, source, limits)
            positions = reader.array(members["positions"], "positions")
            faces = reader.array(members["faces"], "faces")
            fields: dict = {"name": _name(reader.array(members["name"], "name"), source) if "name" in members
                            else Path(source).stem}
            if fps is not None:
                fields["fps"] = fps
            elif "fps" in members:
                fields["fps"] = _scalar(reader.array(members["fps"], "fps"), "fps", source)
            if "times" in members:
                fields["times"] = reader.array(members["times"], "times")
            seq = MeshSequence(positions, faces, **fields)
    except InvalidSequenceError as err:
        raise InputFormatError(f"{source}: {err}") from err
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError) as err:
        raise InputFormatError(f"{source}: cannot read as .npz ({type(err).__name__}: {err})") from err
    if progress is not None:
        progress(seq.n_frames, seq.n_frames)
    return seq


class _MemberReader:
    """Arrays of an open ``.npz``, each checked against its header before it is inflated;
    the inflated bytes of all of them together are bounded by ``limits.max_input_bytes``."""

    def __init__(self, archive: zipfile.ZipFile, source: str, limits: Limits) -> None:
        self.archive, self.source, self.limits = archive, source, limits
        self.inflated = 0

    def array(self, info: zipfile.ZipInfo, key: str) -> np.ndarray:
        what = f"{self.source}: '{key}'"
        with self.archive.open(info) as member:
            version = np.lib.format.read_magic(member)
            if version not in ((1, 0), (2, 0), (3, 0)):
                raise InputFormatError(f"{what}: .npy format version {version} is not known")
            read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) \
                else np.lib.format.read_array_header_2_0
            try:
                shape, fortran, dtype = read_header(member)
            except Exception as err:  # noqa: BLE001 - numpy parses the header as Python source (SyntaxError, TokenError ...)
                raise InputFormatError(f"{what}: cannot read the .npy header ({type(err).__name__})") from None
            if dtype.hasobject:
                raise InputFormatError(f"{what}: an array of Python objects (pickled) is not read")
            self._check_shape(key, shape, what)
            nbytes = math.prod(shape) * dtype.itemsize
            self.inflated += nbytes
            self.limits.check_input(self.inflated, what)
            data = member.read(nbytes + 1)   # inflates no more than the header announces (plus one byte)
        if len(data) != nbytes:
            raise InputFormatError(f"{what}: the header announces {shape} of {dtype} ({nbytes:,} bytes), "
                                   f"the member holds {len(data):,}{' or more' if len(data) > nbytes else ''}")
        return np.frombuffer(data, dtype).reshape(shape, order="F" if fortran else "C")

    def _check_shape(self, key: str, shape: tuple[int, ...], what: str) -> None:
        if key == "positions":
            if len(shape) != 3 or shape[2] != 3:
                raise InputFormatError(f"{what}: positions must have shape (T, V, 3), the header says {shape}")
            self.limits.check_sequence(shape[0], shape[1], what)
        elif key == "faces":
            if len(shape) != 2 or shape[1] != 3:
                raise InputFormatError(f"{what}: faces must have shape (F, 3), the header says {shape}")
            self.limits.check_sequence(0, 0, what, faces=shape[0])
        elif key == "times":
            self.limits.check_sequence(math.prod(shape), 0, what)


def save(seq: MeshSequence, path: str | os.PathLike, *,
         progress: Progress | None = None) -> None:
    """Write ``seq`` to ``path`` (replacing it atomically if it exists)."""
    target = os.fspath(path)
    arrays = {"positions": seq.positions, "faces": seq.faces, "fps": np.float64(seq.fps),
              "name": np.str_(seq.name)}
    if seq.times is not None:
        arrays["times"] = seq.times
    write_atomically(target, lambda f: np.savez(f, **arrays))
    if progress is not None:
        progress(seq.n_frames, seq.n_frames)


def _scalar(value: np.ndarray, key: str, source: str) -> float:
    if value.size != 1 or value.dtype.kind not in "iuf":
        raise InputFormatError(f"{source}: '{key}' must be one number, got {value.dtype} of shape {value.shape}")
    return float(value.reshape(()))


def _name(value: np.ndarray, source: str) -> str:
    if value.size != 1 or value.dtype.kind not in "US":
        raise InputFormatError(f"{source}: 'name' must be one string, got {value.dtype} of shape {value.shape}")
    item = value.reshape(()).item()
    return item.decode("utf-8", "replace") if isinstance(item, bytes) else item


def _sniff(file: BinaryIO) -> bool:
    """A zip archive whose first member is a ``.npy`` array (as ``numpy.savez`` writes)."""
    header = file.read(30)
    if len(header) < 30 or header[:4] != b"PK\x03\x04":
        return False
    name_length = int.from_bytes(header[26:28], "little")
    return file.read(name_length).endswith(b".npy")


register(FormatSpec("npz", (".npz",), load=load, save=save, sniff=_sniff, load_options=("limits",)))
