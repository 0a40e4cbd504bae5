"""Oracles shared by the tests, written once and independently of the library."""

from __future__ import annotations

import numpy as np


def canonical_faces(faces) -> list[tuple[int, int, int]]:
    """The triangles as a sorted list, each rotated to start at its smallest index (a
    rotation keeps the orientation): equal for two face lists that hold the same
    oriented triangles in any order and any rotation (the spec's canonical order)."""
    return sorted(min((a, b, c), (b, c, a), (c, a, b)) for a, b, c in np.asarray(faces).reshape(-1, 3).tolist())
