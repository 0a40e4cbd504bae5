"""Version 1.1 temporal prediction tools (spec section 14): the base of an inter frame.

An inter frame is predicted from its *base*: the previous frame (kind PREVIOUS, as in
1.0), the frame ``distance`` frames back in the segment (REFERENCE), or the linear
extrapolation ``2 q(t-1) - q(t-2)`` (EXTRAPOLATION), or, in version 1.2 with a SHAP
chunk, the frame's low-rank base (LOWRANK, spec section 17).  The stream's TOOL chunk states
R, the most frames back a base may lie; each SEGM then lists per inter frame a mode
byte (error mode in bits 0-1, base kind in bits 2-3) and, for REFERENCE, a distance byte.
Without a TOOL chunk every frame's base is the previous frame and the mode bytes are
those of 1.0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from .bytesio import ByteReader, ByteWriter
from .errors import CorruptStreamError

if TYPE_CHECKING:
    import numpy as np

#: Error-prediction modes (spec section 10).
MODE_NONE, MODE_TEMPORAL, MODE_SPATIAL = 0, 1, 2
MODE_NAMES = ("none", "temporal", "spatial")
#: Base kinds (spec sections 14 and 17).
PREVIOUS, REFERENCE, EXTRAPOLATION, LOWRANK = 0, 1, 2, 3
BASE_NAMES = ("previous", "reference", "extrapolation", "low-rank")
MIN_REFERENCES, MAX_REFERENCES = 2, 255
_ERROR_MODE_MASK, _BASE_SHIFT, _BASE_MASK = 0x03, 2, 0x0C


@dataclass(frozen=True)
class FrameMode:
    """How one inter frame is predicted: error-prediction mode, base kind and, for a
    REFERENCE base, how many frames back the base lies (1 for PREVIOUS)."""

    error_mode: int
    base: int = PREVIOUS
    distance: int = 1

    @property
    def depth(self) -> int:
        """How many earlier frames of the segment the base needs."""
        return 2 if self.base == EXTRAPOLATION else self.distance


def write_tool(references: int) -> bytes:
    w = ByteWriter()
    w.varuint(references)
    return w.getvalue()


def read_tool(payload: memoryview) -> int:
    """R of a TOOL chunk (spec 14.1)."""
    r = ByteReader(payload, "TOOL chunk")
    references = r.varuint(MAX_REFERENCES, "reference count")
    if references < MIN_REFERENCES:
        raise CorruptStreamError(f"TOOL chunk: reference count {references} below {MIN_REFERENCES}")
    r.expect_end()
    return references


def write_frame_modes(w: ByteWriter, modes: list[FrameMode], with_tools: bool) -> None:
    """The SEGM mode field: 1.0 bytes, or 1.1 frame_modes when the stream has TOOL."""
    for mode in modes:
        if not with_tools:
            w.u8(mode.error_mode)
            continue
        w.u8(mode.error_mode | mode.base << _BASE_SHIFT)
        if mode.base == REFERENCE:
            w.u8(mode.distance)


def read_frame_modes(r: ByteReader, count: int, references: int | None, where: str,
                     low_rank: bool = False) -> list[FrameMode]:
    """The modes of a segment's ``count`` inter frames; ``references`` is R, or None
    without a TOOL chunk (then the 1.0 syntax: one error-mode byte per frame);
    ``low_rank``: the stream has a SHAP chunk (base kind LOWRANK allowed)."""
    if references is None:
        modes = bytes(r.take(count))
        if any(m > 2 for m in modes):
            raise CorruptStreamError(f"{where}: unknown error-prediction mode")
        return [FrameMode(m) for m in modes]
    out = []
    for i in range(1, count + 1):
        byte = r.u8()
        error_mode, base = byte & _ERROR_MODE_MASK, (byte & _BASE_MASK) >> _BASE_SHIFT
        if byte >> 4 or error_mode == 3 or (base == LOWRANK and not low_rank):
            raise CorruptStreamError(f"{where}: frame {i} has an unknown mode byte {byte:#04x}")
        distance = 1
        if base == REFERENCE:
            distance = r.u8()
            if not 2 <= distance <= min(references, i):
                raise CorruptStreamError(f"{where}: frame {i} refers {distance} frames back")
        elif base == EXTRAPOLATION and i < 2:
            raise CorruptStreamError(f"{where}: frame {i} extrapolates from frames before its segment")
        out.append(FrameMode(error_mode, base, distance))
    return out


def base_frame(mode: FrameMode, history: list[np.ndarray], low_rank: np.ndarray | None = None) -> np.ndarray:
    """The base b (V, 3) of an inter frame; ``history[d - 1]`` is the frame d back,
    ``low_rank`` the frame's low-rank base (for a LOWRANK base only)."""
    if mode.base == LOWRANK:
        return low_rank
    if mode.base == EXTRAPOLATION:
        return 2 * history[0] - history[1]
    return history[mode.distance - 1]
