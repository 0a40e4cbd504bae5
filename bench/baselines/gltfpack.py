"""gltfpack (npm ``gltfpack``) on the glTF our exporter writes: one morph target per frame.

Filled in once the glTF exporter lands (branch ``gltf``).
"""

from __future__ import annotations

MODES = ("", "-cc")


def available() -> str | None:
    return "the glTF exporter (one morph target per frame) is not merged yet"


def encode(seq, bits: int, mode: str) -> bytes:
    raise NotImplementedError


def decode(data: bytes):
    raise NotImplementedError


def positions(seq, bits, output):
    raise NotImplementedError
