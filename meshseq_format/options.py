"""Encoder options: one frozen dataclass, validated once when it is built."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace

from .errors import InvalidOptionsError

MIN_BITS, DEFAULT_BITS, MAX_BITS = 6, 12, 16
ERROR_MODES = ("cost", "thresholds", "none", "temporal", "spatial")
WEIGHT_MODES = ("auto", "lagrange", "fitted", "uniform")
RESIDUAL_CODINGS = ("auto", "plain", "adaptive")
EFFORTS = ("default", "fast")


@dataclass(frozen=True)
class EncodeOptions:
    """How to encode a sequence.  Only the encoder reads these; the stream records
    everything the decoder needs.

    bits: N_s, quantisation bits spanning frame 0's largest extent (6..16); None (the
        default): ``DEFAULT_BITS`` (12), unless ``max_error`` is given.
    max_error: a tolerance E > 0 in model units instead of bits (lossy on the grid): the
        grid step is 2 E / ratio, the ratio (1.05 .. 3) that codes sample frames in
        the fewest bytes, and the encoder picks, in closed loop, residuals whose every
        decoded coordinate (x, y, z each) lies within E of the input.  Exclusive with
        ``bits``.  None (the default): every coordinate is the nearest grid value.
    keyframe_interval: an intra-coded key frame every K frames (0: only frame 0).
    error_prediction: how each inter frame's error-vector mode is chosen:
        "cost" (the mode that costs fewest bits), "thresholds" (the paper's rule with
        ``thresholds``), or one fixed mode "none" / "temporal" / "spatial".
    thresholds: (t1, t2), -1 <= t1 < t2 < 1, for ``error_prediction="thresholds"``.
    weights: first-stage weights: "lagrange" (the paper's alpha/beta/gamma model),
        "fitted" (least squares per neighbourhood pattern), "uniform" (plain mean), or
        "auto": whichever of the three codes a sample of the frames in the fewest bits.
    references: how many frames back (1 .. 255) an inter frame may take its base from
        (spec 1.1 reference frames; 1: only the previous frame).
    extrapolation: let an inter frame take as base the linear extrapolation of the two
        frames before it (spec 1.1).  With ``references=1`` and no extrapolation the
        stream is a 1.0 stream (unless ``rotation`` or ``low_rank``).
    residual_coding: how the residuals are entropy coded: "plain" (spec section 8, as
        in 1.0), "adaptive" (two-rate probabilities and per-vertex history contexts,
        spec 1.2 section 16), or "auto": adaptive when that makes the stream smaller.
    low_rank: offer every inter frame the low-rank base of a SHAP chunk (spec 1.2,
        section 17) when a few shapes describe the sequence (morph targets, rigid
        parts); it is kept only if the stream is smaller with it.
    rotation: let an inter frame predict its vertices with the rotation-aware first stage
        (spec 1.2 section 15), wherever it codes in fewer bits.
    keep_face_order: reproduce the input's face order and each face's first vertex
        exactly; otherwise faces come back in the canonical order (same triangles,
        same orientation), which costs fewer bits.
    effort: how much the encoder tries.  "default": everything above, each choice by
        its cost.  "fast": one pass and no trials: none of the 1.1 and 1.2 prediction
        tools (``references``, ``extrapolation``, ``rotation`` and ``low_rank`` are not
        tried), no error-vector prediction unless ``error_prediction`` names a fixed
        mode, ``weights="auto"`` taken as "uniform" and ``residual_coding="auto"`` as
        "adaptive".  Several times faster to encode (and faster to decode), at the
        cost of the tools' gains where they pay (README, "Speed and encoding effort").
    """

    bits: int | None = None
    max_error: float | None = None
    keyframe_interval: int = 0
    error_prediction: str = "cost"
    thresholds: tuple[float, float] = (0.3, 0.7)
    weights: str = "auto"
    references: int = 64
    extrapolation: bool = True
    residual_coding: str = "auto"
    low_rank: bool = True
    rotation: bool = True
    keep_face_order: bool = False
    effort: str = "default"

    def __post_init__(self) -> None:
        if self.bits is not None and (not isinstance(self.bits, int) or not MIN_BITS <= self.bits <= MAX_BITS):
            raise InvalidOptionsError(f"bits must be an integer from {MIN_BITS} to {MAX_BITS}, got {self.bits!r}")
        if self.max_error is not None:
            if isinstance(self.max_error, bool) or not isinstance(self.max_error, numbers.Real) or \
                    not math.isfinite(self.max_error) or self.max_error <= 0:
                raise InvalidOptionsError(f"max_error must be a finite number above 0, got {self.max_error!r}")
            object.__setattr__(self, "max_error", float(self.max_error))  # frozen
            if self.bits is not None:
                raise InvalidOptionsError("give bits or max_error, not both: max_error picks the grid")
        if not isinstance(self.keyframe_interval, int) or self.keyframe_interval < 0:
            raise InvalidOptionsError(
                f"keyframe_interval must be a non-negative integer, got {self.keyframe_interval!r}")
        if self.error_prediction not in ERROR_MODES:
            raise InvalidOptionsError(
                f"error_prediction must be one of {', '.join(ERROR_MODES)}, got {self.error_prediction!r}")
        if self.weights not in WEIGHT_MODES:
            raise InvalidOptionsError(f"weights must be one of {', '.join(WEIGHT_MODES)}, got {self.weights!r}")
        if not isinstance(self.references, int) or not 1 <= self.references <= 255:
            raise InvalidOptionsError(f"references must be an integer from 1 to 255, got {self.references!r}")
        if not isinstance(self.extrapolation, bool):
            raise InvalidOptionsError(f"extrapolation must be True or False, got {self.extrapolation!r}")
        if self.residual_coding not in RESIDUAL_CODINGS:
            raise InvalidOptionsError(
                f"residual_coding must be one of {', '.join(RESIDUAL_CODINGS)}, got {self.residual_coding!r}")
        if not isinstance(self.low_rank, bool):
            raise InvalidOptionsError(f"low_rank must be True or False, got {self.low_rank!r}")
        if not isinstance(self.rotation, bool):
            raise InvalidOptionsError(f"rotation must be True or False, got {self.rotation!r}")
        if self.effort not in EFFORTS:
            raise InvalidOptionsError(f"effort must be one of {', '.join(EFFORTS)}, got {self.effort!r}")
        t1, t2 = self.thresholds
        if not -1.0 <= t1 < t2 < 1.0:
            raise InvalidOptionsError(f"thresholds must satisfy -1 <= t1 < t2 < 1, got {self.thresholds!r}")

    def effective(self) -> EncodeOptions:
        """The options the encoder works with: ``effort="fast"`` as the explicit choices
        it stands for (so that its streams are those of these options), else itself."""
        if self.effort != "fast":
            return self
        return replace(self, references=1, extrapolation=False, rotation=False, low_rank=False, effort="default",
                       error_prediction="none" if self.error_prediction in ("cost", "thresholds")
                       else self.error_prediction,
                       weights="uniform" if self.weights == "auto" else self.weights,
                       residual_coding="adaptive" if self.residual_coding == "auto" else self.residual_coding)
