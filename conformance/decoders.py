"""The decoders the runner can check: built-in, reference, or an external command.

Each is a callable ``decode(stream_path) -> Outcome``: the canonical blocks of a decoded
stream, or the kind of error it refused the stream with ("not-a-stream",
"unsupported", "corrupt", "limit", spec section 12; None when only a refusal is known,
as for an external decoder's non-zero exit whose last stderr line names no kind).
"""

from __future__ import annotations

import re
import shlex
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import meshseq_format as ms

from .canonical import Decoded, LayoutError, from_reference
from .reference import ReferenceDecodeError, decode as reference_decode

#: The error kind (spec section 12) of each of meshseq_format's stream errors.
KINDS = {ms.NotAStreamError: "not-a-stream", ms.UnsupportedVersionError: "unsupported",
         ms.CorruptStreamError: "corrupt", ms.LimitExceededError: "limit"}
EXTERNAL_TIMEOUT = 120.0
#: How an external decoder names the kind of a refusal: one of the ": "-separated fields
#: of its last stderr line is the kind ("mydec: corrupt: SEGM 0 truncated").
EXTERNAL_KIND = re.compile(r"(?:^|: )(not-a-stream|unsupported|corrupt|limit)(?::|$)")


@dataclass(frozen=True)
class Outcome:
    decoded: Decoded | None = None
    error_kind: str | None = None
    message: str = ""


def builtin(path: Path) -> Outcome:
    """``meshseq_format``: positions and faces from ``decode``, the grid from ``StreamDecoder``."""
    return builtin_bytes(path.read_bytes())


def reference(path: Path) -> Outcome:
    """``conformance.reference``, the spec-literal decoder."""
    return reference_bytes(path.read_bytes())


def builtin_bytes(data: bytes) -> Outcome:
    """``builtin`` on in-memory bytes."""
    try:
        seq = ms.decode(data)
        grid = np.stack(list(ms.StreamDecoder(data).iter_grid_frames()))
    except ms.MeshseqError as exc:
        return Outcome(error_kind=KINDS.get(type(exc), type(exc).__name__), message=str(exc))
    return Outcome(Decoded.from_arrays(grid, seq.positions, seq.faces))


def reference_bytes(data: bytes) -> Outcome:
    """``reference`` on in-memory bytes."""
    try:
        result = reference_decode(data)
    except ReferenceDecodeError as exc:
        return Outcome(error_kind=exc.kind, message=str(exc))
    return Outcome(from_reference(result))


def external(template: str):
    """A command template with ``{in}`` and ``{out}``: exit 0 and the canonical layout in
    ``{out}``, or a non-zero exit for a refused stream, naming its kind on the last line
    of stderr (``EXTERNAL_KIND``)."""
    if "{in}" not in template or "{out}" not in template:
        raise ValueError("the decoder command must contain {in} and {out}")

    def run(path: Path) -> Outcome:
        with tempfile.TemporaryDirectory(prefix="meshseq-conf-") as tmp:
            out = Path(tmp) / "decoded.bin"
            args = [arg.replace("{in}", str(path)).replace("{out}", str(out)) for arg in shlex.split(template)]
            try:
                proc = subprocess.run(args, capture_output=True, timeout=EXTERNAL_TIMEOUT)
            except subprocess.TimeoutExpired:
                return Outcome(error_kind="timeout", message=f"no exit within {EXTERNAL_TIMEOUT:.0f} s")
            except OSError as exc:
                return Outcome(error_kind="cannot-run", message=str(exc))
            stderr = proc.stderr.decode("utf-8", "replace").strip().splitlines()
            last = stderr[-1] if stderr else ""
            if proc.returncode != 0:
                named = EXTERNAL_KIND.search(last)
                return Outcome(error_kind=named.group(1) if named else None,
                               message=f"exit status {proc.returncode}: {last}".strip())
            try:
                return Outcome(Decoded.from_bytes(out.read_bytes()))
            except (OSError, LayoutError) as exc:
                return Outcome(error_kind="bad-output", message=f"exit 0 but {exc}")

    return run
