"""Distortion and rate metrics for mesh sequences.

Every function takes the original and the decoded positions, either as ``(T, V, 3)``
arrays or as ``MeshSequence`` objects, and computes in float64.

- ``snr_db``: the paper's eq. (17), ``10 log10(sum |c|^2 / sum |c - c^|^2)`` over all
  frames and vertices (raw coordinates, no centring).
- ``kg_error``: the Karni-Gotsman error in percent,
  ``100 ||A - A~||_F / ||A - E(A)||_F`` with ``E(A)`` each frame's mean vertex.
  On data centred per frame, ``snr_db == 20 log10(100 / kg_error)``.
- ``max_error`` / ``rms_error``: max and RMS length of the per-vertex error vectors.
- ``bpvf``: bits per vertex per frame, ``8 n_bytes / (V T)``.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidSequenceError
from .model import MeshSequence

__all__ = ["bpvf", "kg_error", "max_error", "rms_error", "snr_db"]

def _positions(x: np.ndarray | MeshSequence, what: str) -> np.ndarray:
    arr = x.positions if isinstance(x, MeshSequence) else x
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim == 2 and arr.shape[1] == 3:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidSequenceError(f"{what} positions must have shape (T, V, 3), got {arr.shape}")
    return arr


def _pair(original: np.ndarray | MeshSequence,
          decoded: np.ndarray | MeshSequence) -> tuple[np.ndarray, np.ndarray]:
    a = _positions(original, "original")
    b = _positions(decoded, "decoded")
    if a.shape != b.shape:
        raise InvalidSequenceError(f"original {a.shape} and decoded {b.shape} positions differ in shape")
    return a, b


def _squared_error(a: np.ndarray, b: np.ndarray) -> float:
    d = a - b
    return float(np.einsum("ijk,ijk->", d, d))


def snr_db(original: np.ndarray | MeshSequence, decoded: np.ndarray | MeshSequence) -> float:
    """Signal-to-noise ratio in dB (eq. 17); ``inf`` when decoded equals original."""
    a, b = _pair(original, decoded)
    noise = _squared_error(a, b)
    signal = float(np.einsum("ijk,ijk->", a, a))
    if noise == 0.0:
        return math.inf
    if signal == 0.0:
        return -math.inf
    return 10.0 * math.log10(signal / noise)


def kg_error(original: np.ndarray | MeshSequence, decoded: np.ndarray | MeshSequence) -> float:
    """Karni-Gotsman error in percent; 0 when identical, ``inf`` when the original
    has no spread around its per-frame means but the decoded data differs."""
    a, b = _pair(original, decoded)
    noise = _squared_error(a, b)
    if noise == 0.0:
        return 0.0
    centred = a - a.mean(axis=1, keepdims=True)
    spread = float(np.einsum("ijk,ijk->", centred, centred))
    if spread == 0.0:
        return math.inf
    return 100.0 * math.sqrt(noise / spread)


def _error_lengths_sq(original: np.ndarray | MeshSequence,
                      decoded: np.ndarray | MeshSequence) -> np.ndarray:
    a, b = _pair(original, decoded)
    d = a - b
    return np.einsum("ijk,ijk->ij", d, d)


def max_error(original: np.ndarray | MeshSequence, decoded: np.ndarray | MeshSequence) -> float:
    """Largest distance between an original vertex and its decoded position."""
    sq = _error_lengths_sq(original, decoded)
    return math.sqrt(float(sq.max())) if sq.size else 0.0


def rms_error(original: np.ndarray | MeshSequence, decoded: np.ndarray | MeshSequence) -> float:
    """Root mean square of the vertex error-vector lengths over all frames and vertices."""
    sq = _error_lengths_sq(original, decoded)
    return math.sqrt(float(sq.mean())) if sq.size else 0.0


def bpvf(n_bytes: int, n_vertices: int, n_frames: int) -> float:
    """Bits per vertex per frame: ``8 * n_bytes / (n_vertices * n_frames)``."""
    if n_vertices <= 0 or n_frames <= 0:
        raise InvalidSequenceError(
            f"bpvf needs at least one vertex and one frame, got V={n_vertices}, T={n_frames}")
    if n_bytes < 0:
        raise InvalidSequenceError(f"bpvf needs a non-negative byte count, got {n_bytes}")
    return 8.0 * n_bytes / (n_vertices * n_frames)
