"""Headless pictures of a mesh sequence: PNG stills and animated GIFs, optionally with
each vertex coloured by its reconstruction error.

Rendering is deliberately simple and dependency-light (matplotlib's Agg canvas, no
OpenGL): an orthographic camera looking at the centre of the whole sequence's bounding
box from ``azimuth``/``elevation``, triangles drawn back to front (painter's algorithm)
with two-sided Lambert shading.  The camera and the axis limits are fixed over all
frames, so an animation does not jitter.  Error maps colour each triangle by the mean
error of its three vertices, shaded the same way, with a colour bar.

matplotlib is an optional dependency (the ``preview`` extra); ``UnavailableError`` says so
when it is missing.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from meshseq_format.errors import InvalidOptionsError, UnavailableError
from meshseq_format.model import Progress


_SURFACE_RGB = np.array([0.62, 0.72, 0.86])
_LIGHT = np.array([0.35, 0.45, 0.82])
_AMBIENT = 0.25
MAX_GIF_FRAMES = 2000


def default_frames(n_frames: int, animated: bool) -> list[int]:
    """What to show without ``--frames``: a GIF plays every frame (every k-th beyond
    300), a still shows up to four evenly spaced frames, first and last included."""
    if animated:
        return list(range(0, n_frames, math.ceil(n_frames / 300)))
    return sorted({round(k * (n_frames - 1) / 3) for k in range(4)})


@dataclass(frozen=True)
class PreviewOptions:
    """How to draw: image size in pixels, camera angles in degrees, GIF frame rate,
    and for error maps the colour scale's upper end (None: the largest error shown)."""

    width: int = 800
    height: int = 600
    azimuth: float = 30.0
    elevation: float = 20.0
    fps: float = 15.0
    error_scale: float | None = None

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 16 <= value <= 8192:
                raise InvalidOptionsError(f"{name} must be an integer in 16..8192, got {value!r}")
        for name in ("azimuth", "elevation"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidOptionsError(f"{name} must be a finite angle in degrees")
        if not (math.isfinite(self.fps) and 0 < self.fps <= 100):
            raise InvalidOptionsError(f"fps must be in (0, 100], got {self.fps}")
        if self.error_scale is not None and not (math.isfinite(self.error_scale) and self.error_scale > 0):
            raise InvalidOptionsError(f"error_scale must be a positive number, got {self.error_scale}")


def parse_frames(spec: str, n_frames: int) -> list[int]:
    """Frame numbers from ``"7"``, ``"0,10,20"`` or a slice ``"start:stop[:step]"``
    (Python semantics, negative numbers count from the end)."""
    frames: list[int] = []
    for part in spec.split(","):
        part = part.strip()
        try:
            if ":" in part:
                fields = [int(f) if f.strip() else None for f in part.split(":")]
                if len(fields) > 3 or fields[-1] == 0 and len(fields) == 3:
                    raise ValueError
                frames.extend(range(n_frames)[slice(*fields)])
            else:
                index = int(part)
                if not -n_frames <= index < n_frames:
                    raise InvalidOptionsError(f"frame {index} is outside the sequence's {n_frames} frames")
                frames.append(index % n_frames)
        except ValueError:
            raise InvalidOptionsError(f"bad frame list {spec!r}: use N, N,M,... or START:STOP[:STEP]") from None
    if not frames:
        raise InvalidOptionsError(f"frame list {spec!r} selects no frame of the {n_frames}")
    return frames


def check_available() -> None:
    """matplotlib (and Pillow, which it depends on) or an ``UnavailableError``."""
    try:
        import matplotlib  # noqa: F401
        import PIL  # noqa: F401
    except ImportError:
        raise UnavailableError("pictures need matplotlib: pip install 'meshseq[preview]'") from None


class _Camera:
    """Orthographic view of a fixed box: rotation, projection and axis limits."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, azimuth: float, elevation: float, aspect: float):
        az, el = math.radians(azimuth), math.radians(elevation)
        right = np.array([math.cos(az), 0.0, -math.sin(az)])
        toward = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
        up = np.cross(toward, right)
        self.rotation = np.stack([right, up, toward])  # rows: screen x, screen y, depth (toward viewer)
        self.centre = (lo + hi) / 2
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        extent = np.abs((corners - self.centre) @ self.rotation[:2].T).max(axis=0)
        half_w, half_h = max(extent[0], extent[1] * aspect), max(extent[1], extent[0] / aspect)
        if not half_w > 0:
            half_w, half_h = 1.0, 1.0 / aspect
        self.xlim = (-1.05 * half_w, 1.05 * half_w)
        self.ylim = (-1.05 * half_h, 1.05 * half_h)

    def project(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.centre) @ self.rotation.T


def _shade(view: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Back-to-front face order and the Lambert factor of each face (in that order)."""
    a, b, c = view[faces[:, 0]], view[faces[:, 1]], view[faces[:, 2]]
    normals = np.cross(b - a, c - a)
    lengths = np.linalg.norm(normals, axis=1)
    lengths[lengths == 0] = 1.0
    light = _LIGHT / np.linalg.norm(_LIGHT)
    lambert = _AMBIENT + (1 - _AMBIENT) * np.abs(normals @ light) / lengths
    order = np.argsort((a[:, 2] + b[:, 2] + c[:, 2]), kind="stable")
    return order, lambert[order]


class _Renderer:
    """One matplotlib figure reused for every frame of a picture."""

    def __init__(self, positions: np.ndarray, faces: np.ndarray, options: PreviewOptions,
                 errors: np.ndarray | None, panels: int = 1):
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.figure import Figure

        self.faces = np.asarray(faces, dtype=np.int64)
        lo, hi = positions.min(axis=(0, 1)).astype(np.float64), positions.max(axis=(0, 1)).astype(np.float64)
        columns = math.ceil(math.sqrt(panels))
        rows = math.ceil(panels / columns)
        panel_aspect = (options.width / columns) / (options.height / rows)
        self.camera = _Camera(lo, hi, options.azimuth, options.elevation, panel_aspect)
        self.errors = errors
        self.cmap = matplotlib.colormaps["inferno"]
        largest = float(errors.max()) if errors is not None and errors.max() > 0 else 1.0
        self.error_scale = options.error_scale or largest
        dpi = 100
        self.figure = Figure(figsize=(options.width / dpi, options.height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        right = 0.86 if errors is not None else 1.0
        self.axes, self.collections, self.titles = [], [], []
        for k in range(panels):
            r, c = divmod(k, columns)
            ax = self.figure.add_axes([c * right / columns, 1 - (r + 1) / rows, right / columns, 1 / rows])
            ax.set_xlim(*self.camera.xlim)
            ax.set_ylim(*self.camera.ylim)
            ax.set_aspect("equal")
            ax.set_axis_off()
            collection = PolyCollection([], edgecolors="none", antialiaseds=False)
            ax.add_collection(collection)
            self.axes.append(ax)
            self.collections.append(collection)
            self.titles.append(ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9))
        if errors is not None:
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import Normalize

            bar_axes = self.figure.add_axes([0.87, 0.1, 0.025, 0.8])
            mappable = ScalarMappable(norm=Normalize(0.0, self.error_scale), cmap=self.cmap)
            bar = self.figure.colorbar(mappable, cax=bar_axes)
            bar.set_label("vertex error (scene units)")

    def draw(self, panel: int, frame: np.ndarray, title: str, error: np.ndarray | None = None) -> None:
        view = self.camera.project(frame)
        order, lambert = _shade(view, self.faces)
        faces = self.faces[order]
        if error is None:
            colours = lambert[:, None] * _SURFACE_RGB
        else:
            face_error = error[faces].mean(axis=1) / self.error_scale
            colours = self.cmap(np.clip(face_error, 0, 1))[:, :3] * (0.55 + 0.45 * lambert[:, None])
        collection = self.collections[panel]
        collection.set_verts(view[faces][:, :, :2])
        collection.set_facecolors(np.clip(colours, 0, 1))
        self.titles[panel].set_text(title)

    def image(self) -> np.ndarray:
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].copy()


def vertex_errors(original: np.ndarray, decoded: np.ndarray) -> np.ndarray:
    """Per frame and vertex, the Euclidean distance between original and decoded positions."""
    return np.linalg.norm(np.asarray(original, np.float64) - np.asarray(decoded, np.float64), axis=2)


def render_png(positions: np.ndarray, faces: np.ndarray, frames: Sequence[int], options: PreviewOptions,
               errors: np.ndarray | None = None, progress: Progress | None = None) -> bytes:
    """A PNG of the chosen frames, one panel each (a contact sheet for several).

    positions: (T, V, 3); errors: (T, V) per-vertex errors to colour by, or None.
    """
    check_available()
    from PIL import Image

    renderer = _Renderer(positions, faces, options, errors, panels=len(frames))
    for k, t in enumerate(frames):
        renderer.draw(k, positions[t], f"frame {t}", None if errors is None else errors[t])
        if progress:
            progress(k + 1, len(frames))
    buffer = io.BytesIO()
    Image.fromarray(renderer.image()).save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def render_gif(positions: np.ndarray, faces: np.ndarray, frames: Sequence[int], options: PreviewOptions,
               errors: np.ndarray | None = None, progress: Progress | None = None) -> bytes:
    """An endlessly looping GIF playing the chosen frames at ``options.fps``."""
    check_available()
    from PIL import Image

    if len(frames) > MAX_GIF_FRAMES:
        raise InvalidOptionsError(f"{len(frames)} frames is too many for a GIF (at most {MAX_GIF_FRAMES}); "
                                  "pick some with --frames, e.g. 0::5")
    renderer = _Renderer(positions, faces, options, errors)
    images = []
    for k, t in enumerate(frames):
        renderer.draw(0, positions[t], f"frame {t}", None if errors is None else errors[t])
        images.append(Image.fromarray(renderer.image()).quantize(colors=255, method=Image.Quantize.MEDIANCUT))
        if progress:
            progress(k + 1, len(frames))
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:],
                   duration=max(20, round(1000 / options.fps)), loop=0, disposal=1)
    return buffer.getvalue()
