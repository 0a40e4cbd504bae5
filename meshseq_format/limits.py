"""The resource policy for untrusted input: one frozen dataclass every reader obeys.

Each reader (the ``.msq`` decoder, the ``.msq.glb`` extension, and every converter:
npz, OBJ files and tar archives, glTF, point caches) checks the sizes and counts a
file announces against these limits, and against the bytes actually present, before
it allocates memory for them; decompression is streamed and stops at the bound.  A
reader that would go beyond a limit raises ``LimitExceededError`` (a ``MeshseqError``).
The counts are the spec's (section 12); the byte bounds are this implementation's and
may be raised (``dataclasses.replace(DEFAULT_LIMITS, max_sequence_bytes=8 << 30)``)
for bigger trusted data.
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InvalidOptionsError, LimitExceededError
from .model import MAX_FACES, MAX_FRAMES, MAX_VERTICES

#: Bytes of one decoded vertex-frame: three float32 coordinates.
VERTEX_FRAME_BYTES = 12


@dataclass(frozen=True)
class Limits:
    """What one input may make a reader allocate.

    max_vertices, max_faces, max_frames: the spec's limits (section 12).
    max_sequence_bytes: the float32 positions (12 bytes per vertex-frame) of a sequence
        a reader builds, or ``decode()`` returns, and the decoder's working memory.
    decode_expansion: ``decode()`` may also allocate this multiple of the stream's own
        size, when that is larger than ``max_sequence_bytes``.
    max_input_bytes: bytes read or decompressed from one input: a file, the expanded
        members of an archive or ``.npz`` together, a glTF's buffers and data URIs together.
    max_members: members of an archive (tar entries, ``.npz`` arrays) looked at.
    max_json_depth: nesting of a glTF JSON document (arrays and objects).
    """

    max_vertices: int = MAX_VERTICES
    max_faces: int = MAX_FACES
    max_frames: int = MAX_FRAMES
    max_sequence_bytes: int = 1 << 30
    decode_expansion: int = 256
    max_input_bytes: int = 1 << 30
    max_members: int = 1 << 20
    max_json_depth: int = 64

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise InvalidOptionsError(f"limits: {name} must be a positive integer, got {value!r}")

    def check_sequence(self, frames: int, vertices: int, what: str, faces: int = 0) -> None:
        """Refuse a sequence of ``frames`` x ``vertices`` (and ``faces``) beyond the limits,
        before anything is allocated for it; ``what`` starts the message."""
        for count, limit, name in ((frames, self.max_frames, "frames"), (vertices, self.max_vertices, "vertices"),
                                   (faces, self.max_faces, "faces")):
            if count > limit:
                raise LimitExceededError(f"{what}: {count:,} {name} exceed the limit of {limit:,}")
        size = VERTEX_FRAME_BYTES * frames * vertices
        if size > self.max_sequence_bytes:
            raise LimitExceededError(
                f"{what}: {frames:,} frames x {vertices:,} vertices need {_mib(size)} of positions, more than "
                f"the limit of {_mib(self.max_sequence_bytes)} (raise Limits.max_sequence_bytes for trusted data)")

    def check_input(self, size: int, what: str) -> None:
        """Refuse ``size`` bytes of input (read or decompressed) beyond ``max_input_bytes``."""
        if size > self.max_input_bytes:
            raise LimitExceededError(f"{what}: more than {_mib(self.max_input_bytes)} of input "
                                     f"(raise Limits.max_input_bytes for trusted data)")

    def check_members(self, count: int, what: str) -> None:
        if count > self.max_members:
            raise LimitExceededError(f"{what}: more than {self.max_members:,} members")

    def decode_budget(self, stream_bytes: int) -> int:
        """Bytes ``decode()`` may allocate for a stream of ``stream_bytes``."""
        return max(self.max_sequence_bytes, self.decode_expansion * stream_bytes)


def _mib(size: int) -> str:
    return f"{size / (1 << 20):,.0f} MiB" if size >= 1 << 20 else f"{size:,} bytes"


DEFAULT_LIMITS = Limits()
