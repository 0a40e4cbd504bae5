"""The project's own stream, ``.msq`` (``meshseq_format.read`` / ``write``), in the
registry: recognised by its magic bytes or its suffix."""

from __future__ import annotations

import dataclasses
import os
from typing import BinaryIO

from meshseq_format import container, decoder, encoder
from meshseq_format.errors import errors_named
from meshseq_format.limits import Limits
from meshseq_format.model import MeshSequence, Progress
from meshseq_format.options import EncodeOptions

from .registry import FormatSpec, register


def load(path: str | os.PathLike, *, fps: float | None = None, progress: Progress | None = None,
         limits: Limits | None = None) -> MeshSequence:
    """Decode a ``.msq`` file; ``fps``, when given, replaces the stream's frame rate."""
    source = os.fspath(path)
    with errors_named(source):
        seq = decoder.read(source, limits)
    return dataclasses.replace(seq, fps=fps) if fps is not None else seq


def save(seq: MeshSequence, path: str | os.PathLike, *, options: EncodeOptions | None = None,
         progress: Progress | None = None) -> None:
    """Encode ``seq`` with ``options`` into a ``.msq`` file (written atomically)."""
    encoder.write(path, seq, options, progress)


def _sniff(file: BinaryIO) -> bool:
    return file.read(len(container.MAGIC)) == container.MAGIC


FORMAT = register(FormatSpec("msq", (".msq",), load=load, save=save, sniff=_sniff, load_options=("limits",),
                            save_options=("options",)))
