"""NumPy ``.npz`` archives: ``positions`` (T, V, 3), ``faces`` (F, 3) and optional
``fps`` (scalar), ``times`` (T,) and ``name`` (string).

Reading needs no pickle.  Writing stores the same keys (``times`` only when the
sequence has them; sub-meshes are not stored), uncompressed, through a temporary
file that replaces the target only when complete.
"""

from __future__ import annotations

import os
import zipfile
import zlib
from pathlib import Path
from typing import BinaryIO

import numpy as np

from meshseq_format.bytesio import write_atomically
from meshseq_format.errors import InputFormatError, InvalidSequenceError
from meshseq_format.model import MeshSequence, Progress

from .registry import FormatSpec, register

REQUIRED_KEYS = ("positions", "faces")


def load(path: str | os.PathLike, *, fps: float | None = None,
         progress: Progress | None = None) -> MeshSequence:
    """Read an ``.npz`` sequence.  ``fps``, when given, replaces the file's own frame
    rate; without either the rate is the model's default (30).  The name defaults to
    the file's stem."""
    source = os.fspath(path)
    try:
        data = np.load(source, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise InputFormatError(f"{source}: a single .npy array, not an .npz archive")
        with data:
            missing = [key for key in REQUIRED_KEYS if key not in data.files]
            if missing:
                raise InputFormatError(f"{source}: missing key(s) {', '.join(missing)} "
                                       f"(found: {', '.join(data.files) or 'none'})")
            fields: dict = {"name": _name(data, source) if "name" in data.files else Path(source).stem}
            if fps is not None:
                fields["fps"] = fps
            elif "fps" in data.files:
                fields["fps"] = _scalar(data["fps"], "fps", source)
            if "times" in data.files:
                fields["times"] = data["times"]
            seq = MeshSequence(data["positions"], data["faces"], **fields)
    except InvalidSequenceError as err:
        raise InputFormatError(f"{source}: {err}") from err
    except FileNotFoundError as err:
        raise InputFormatError(f"{source}: no such file") from err
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise InputFormatError(f"{source}: cannot read as .npz ({err})") from err
    if progress is not None:
        progress(seq.n_frames, seq.n_frames)
    return seq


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


def _name(data: np.lib.npyio.NpzFile, source: str) -> str:
    value = data["name"]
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


register(FormatSpec("npz", (".npz",), load=load, save=save, sniff=_sniff))
