"""The data model: an isomorphic triangle-mesh sequence.

A ``MeshSequence`` is one set of triangles and T frames of vertex positions.  It is
validated once, on construction; afterwards every stage may rely on its invariants.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .errors import InvalidSequenceError

if TYPE_CHECKING:
    import numpy as np

MAX_VERTICES = 1 << 26
MAX_FACES = 1 << 27
MAX_FRAMES = 1 << 24
#: Frames per second of a sequence (and a stream, a file) that says nothing about time.
DEFAULT_FPS = 30.0

Progress = Callable[[int, "int | None"], None]
"""The progress protocol: ``progress(done, total)`` after each unit of work (frames);
``total`` is None while it is not known (a compressed archive being read), and the
last call is ``(T, T)``."""


@dataclass(frozen=True)
class SubMesh:
    """A named part of the sequence: vertices ``[vertex_start, vertex_start+vertex_count)``
    and faces ``[face_start, face_start+face_count)``, e.g. one glTF primitive."""

    name: str
    vertex_start: int
    vertex_count: int
    face_start: int
    face_count: int
    mesh_name: str = ""
    primitive: int = 0


@dataclass(frozen=True, eq=False)
class MeshSequence:
    """Frames of one triangle mesh whose connectivity never changes.

    positions: (T, V, 3) float32, frame t's vertex positions.
    faces: (F, 3) int64 vertex indices, counter-clockwise triangles.
    fps: frames per second (frame t is at time ``t / fps``) unless ``times`` is given.
    times: optional (T,) float64 strictly increasing frame times in seconds.
    """

    positions: np.ndarray
    faces: np.ndarray
    fps: float = DEFAULT_FPS
    times: np.ndarray | None = None
    name: str = ""
    submeshes: tuple[SubMesh, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        import numpy as np   # here, not above: the model's limits and records load without numpy (meshseq info)

        positions = np.asarray(self.positions)
        faces = np.asarray(self.faces)
        if positions.ndim != 3 or positions.shape[2] != 3:
            raise InvalidSequenceError(f"positions must have shape (T, V, 3), got {positions.shape}")
        n_frames, n_vertices, _ = positions.shape
        if n_frames == 0:
            raise InvalidSequenceError("a sequence needs at least one frame (T = 0)")
        if n_vertices == 0:
            raise InvalidSequenceError("a sequence needs at least one vertex (V = 0)")
        if n_frames > MAX_FRAMES or n_vertices > MAX_VERTICES:
            raise InvalidSequenceError(
                f"{n_frames} frames x {n_vertices} vertices exceeds the limits "
                f"({MAX_FRAMES} frames, {MAX_VERTICES} vertices)")
        if not np.issubdtype(positions.dtype, np.floating) and not np.issubdtype(positions.dtype, np.integer):
            raise InvalidSequenceError(f"positions must be numeric, got dtype {positions.dtype}")
        positions = np.ascontiguousarray(positions, dtype=np.float32)
        if not np.isfinite(positions).all():
            bad = np.argwhere(~np.isfinite(positions))[0]
            raise InvalidSequenceError(f"positions contain NaN or Inf (frame {bad[0]}, vertex {bad[1]})")
        if faces.size == 0:
            faces = np.zeros((0, 3), dtype=np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise InvalidSequenceError(f"faces must have shape (F, 3), got {faces.shape}")
        if not np.issubdtype(faces.dtype, np.integer):
            if not np.issubdtype(faces.dtype, np.floating) or not np.all(faces == np.round(faces)):
                raise InvalidSequenceError(f"faces must hold integer vertex indices, got dtype {faces.dtype}")
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        if len(faces) > MAX_FACES:
            raise InvalidSequenceError(f"{len(faces)} faces exceeds the limit of {MAX_FACES}")
        if faces.size and (faces.min() < 0 or faces.max() >= n_vertices):
            raise InvalidSequenceError(
                f"face indices must lie in [0, {n_vertices - 1}], found {faces.min()}..{faces.max()}")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InvalidSequenceError(f"fps must be a positive number, got {self.fps}")
        times = self.times
        if times is not None:
            times = np.ascontiguousarray(times, dtype=np.float64)
            if times.shape != (n_frames,):
                raise InvalidSequenceError(f"times must have shape ({n_frames},), got {times.shape}")
            if not np.isfinite(times).all() or np.any(np.diff(times) <= 0):
                raise InvalidSequenceError("times must be finite and strictly increasing")
        submeshes = tuple(self.submeshes)
        for sub in submeshes:
            if not isinstance(sub, SubMesh):
                raise InvalidSequenceError(f"submeshes must be SubMesh objects, got {type(sub).__name__}")
            if (sub.vertex_start < 0 or sub.vertex_count < 0 or sub.vertex_start + sub.vertex_count > n_vertices
                    or sub.face_start < 0 or sub.face_count < 0 or sub.face_start + sub.face_count > len(faces)):
                raise InvalidSequenceError(f"sub-mesh {sub.name!r} ranges lie outside the sequence")
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "fps", float(self.fps))
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "submeshes", submeshes)

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def n_vertices(self) -> int:
        return self.positions.shape[1]

    @property
    def n_faces(self) -> int:
        return self.faces.shape[0]

    def frame_times(self) -> np.ndarray:
        """Time of each frame in seconds."""
        import numpy as np

        if self.times is not None:
            return self.times
        return np.arange(self.n_frames, dtype=np.float64) / self.fps

    def __repr__(self) -> str:
        return (f"MeshSequence(name={self.name!r}, frames={self.n_frames}, vertices={self.n_vertices}, "
                f"faces={self.n_faces}, fps={self.fps:g}, submeshes={len(self.submeshes)})")
