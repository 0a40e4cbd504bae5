"""Encoder options: one frozen dataclass, validated once when it is built."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InvalidOptionsError

ERROR_MODES = ("cost", "thresholds", "none", "temporal", "spatial")
WEIGHT_MODES = ("auto", "lagrange", "fitted", "uniform")


@dataclass(frozen=True)
class EncodeOptions:
    """How to encode a sequence.  Only the encoder reads these; the stream records
    everything the decoder needs.

    bits: N_s, quantisation bits spanning frame 0's largest extent (6..16).
    keyframe_interval: an intra-coded key frame every K frames (0: only frame 0).
    error_prediction: how each inter frame's error-vector mode is chosen:
        "cost" (the mode that costs fewest bits), "thresholds" (the paper's rule with
        ``thresholds``), or one fixed mode "none" / "temporal" / "spatial".
    thresholds: (t1, t2), t1 < t2 < 1, for ``error_prediction="thresholds"``.
    weights: first-stage weights: "lagrange" (the paper's alpha/beta/gamma model),
        "fitted" (least squares per neighbourhood pattern), "uniform" (plain mean), or
        "auto": whichever of the three codes a sample of the frames in the fewest bits.
    keep_face_order: reproduce the input's face order and each face's first vertex
        exactly; otherwise faces come back in the canonical order (same triangles,
        same orientation), which costs fewer bits.
    """

    bits: int = 12
    keyframe_interval: int = 0
    error_prediction: str = "cost"
    thresholds: tuple[float, float] = (0.3, 0.7)
    weights: str = "auto"
    keep_face_order: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.bits, int) or not 6 <= self.bits <= 16:
            raise InvalidOptionsError(f"bits must be an integer from 6 to 16, got {self.bits!r}")
        if not isinstance(self.keyframe_interval, int) or self.keyframe_interval < 0:
            raise InvalidOptionsError(
                f"keyframe_interval must be a non-negative integer, got {self.keyframe_interval!r}")
        if self.error_prediction not in ERROR_MODES:
            raise InvalidOptionsError(
                f"error_prediction must be one of {', '.join(ERROR_MODES)}, got {self.error_prediction!r}")
        if self.weights not in WEIGHT_MODES:
            raise InvalidOptionsError(f"weights must be one of {', '.join(WEIGHT_MODES)}, got {self.weights!r}")
        t1, t2 = self.thresholds
        if not -1.0 <= t1 < t2 < 1.0:
            raise InvalidOptionsError(f"thresholds must satisfy -1 <= t1 < t2 < 1, got {self.thresholds!r}")
