"""Interactive playback of a sequence in an open3d window (the optional ``viewer`` extra).

open3d is large and needs a display, so both are checked up front and reported as
``UnavailableError`` with what to do instead; nothing here runs in the test suite's
headless environment beyond those checks.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from meshseq_format.errors import UnavailableError
from meshseq_format.model import MeshSequence


def check_available() -> None:
    """Raise ``UnavailableError`` unless open3d imports and a display is reachable."""
    try:
        import open3d  # noqa: F401
    except ModuleNotFoundError as exc:
        if exc.name != "open3d":
            raise UnavailableError(f"open3d is installed but cannot be imported: {exc}") from None
        raise UnavailableError("'meshseq view' needs open3d: pip install 'meshseq[viewer]' "
                               "(or use 'meshseq preview' for pictures)") from None
    except ImportError as exc:  # typically a missing system library
        raise UnavailableError(f"open3d is installed but cannot be imported: {exc}") from None
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UnavailableError("'meshseq view' needs a display and neither DISPLAY nor WAYLAND_DISPLAY is set; "
                               "'meshseq preview' draws pictures without one")


def play(seq: MeshSequence, fps: float, loop: bool = True) -> None:
    """Show ``seq`` at ``fps`` frames per second until the window is closed (or, with
    ``loop=False``, until the last frame)."""
    import open3d as o3d

    check_available()
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(seq.positions[0].astype(np.float64)),
                                     o3d.utility.Vector3iVector(np.asarray(seq.faces, dtype=np.int32)))
    mesh.compute_vertex_normals()
    window = o3d.visualization.Visualizer()
    if not window.create_window(window_name=f"meshseq: {seq.name or 'sequence'}", width=1024, height=768):
        raise UnavailableError("open3d could not open a window on this display")
    try:
        window.add_geometry(mesh)
        period = 1.0 / fps
        t = 0
        next_time = time.perf_counter()
        while True:
            mesh.vertices = o3d.utility.Vector3dVector(seq.positions[t].astype(np.float64))
            mesh.compute_vertex_normals()
            window.update_geometry(mesh)
            if not window.poll_events():
                return
            window.update_renderer()
            next_time += period
            time.sleep(max(0.0, next_time - time.perf_counter()))
            t += 1
            if t == seq.n_frames:
                if not loop:
                    return
                t = 0
    finally:
        window.destroy_window()
