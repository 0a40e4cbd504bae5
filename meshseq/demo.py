"""A procedural demo sequence: a ringed tentacle that curls, sways and twists.

The mesh is a tapered tube with an open base (a boundary loop) and a rounded, closed
tip.  Its centre line bends with two travelling curvature waves and twists about
itself, integrated as a chain of small rotations, so the motion is smooth in space and
time like skinned or simulated content.  Fully deterministic.
"""

from __future__ import annotations

import numpy as np

from meshseq_format.errors import InvalidOptionsError
from meshseq_format.model import DEFAULT_FPS, MeshSequence

LENGTH = 1.0
BASE_RADIUS = 0.12


def _rotations(omega: np.ndarray) -> np.ndarray:
    """Rotation matrices ``exp([omega]x)`` (Rodrigues) for rotation vectors ``(..., 3)``."""
    angle = np.linalg.norm(omega, axis=-1)
    safe = np.where(angle > 1e-12, angle, 1.0)
    k = omega / safe[..., None]
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    cross = np.stack([np.stack([zero, -kz, ky], -1),
                      np.stack([kz, zero, -kx], -1),
                      np.stack([-ky, kx, zero], -1)], -2)
    s = np.sin(angle)[..., None, None]
    c = (1.0 - np.cos(angle))[..., None, None]
    eye = np.broadcast_to(np.eye(3), cross.shape)
    return eye + s * cross + c * (cross @ cross)


def _midpoints(k: np.ndarray) -> np.ndarray:
    return 0.5 * (k[:, 1:] + k[:, :-1])


def demo_sequence(frames: int = 60, resolution: int = 48) -> MeshSequence:
    """A curling tentacle: ``resolution`` vertices around, ``3 * resolution`` rings
    along the body plus a rounded tip; 7,489 vertices and 14,928 triangles at the
    default resolution, 30 frames per second."""
    if not isinstance(frames, (int, np.integer)) or frames < 1:
        raise InvalidOptionsError(f"frames must be a positive integer, got {frames!r}")
    if not isinstance(resolution, (int, np.integer)) or not 3 <= resolution <= 1024:
        raise InvalidOptionsError(f"resolution must be an integer from 3 to 1024, got {resolution!r}")
    n_around, n_rings, n_cap = int(resolution), 3 * int(resolution), max(1, int(resolution) // 4)

    s = np.linspace(0.0, LENGTH, n_rings)                      # arc length of each ring
    t = np.arange(frames, dtype=np.float64)[:, None] / DEFAULT_FPS     # (T, 1) seconds
    ramp = 1.0 - np.exp(-3.0 * t)                              # ease in from rest
    u = s / LENGTH
    curl = 1.2 + 4.5 * u ** 1.5
    kappa_x = ramp * curl * np.sin(2 * np.pi * (0.45 * t - 0.7 * u))
    kappa_y = ramp * 0.6 * curl * np.cos(2 * np.pi * (0.3 * t - 0.4 * u) + 0.5)
    twist = ramp * 2.0 * np.sin(2 * np.pi * 0.2 * t) * (0.5 + u)

    ds = np.diff(s)
    omega = np.stack([_midpoints(kappa_x), _midpoints(kappa_y), _midpoints(twist)], -1) * ds[None, :, None]
    steps = _rotations(omega)                                  # (T, rings-1, 3, 3)
    half = _rotations(0.5 * omega)

    n_frames = frames
    frame_rot = np.empty((n_frames, n_rings, 3, 3))
    centre = np.empty((n_frames, n_rings, 3))
    frame_rot[:, 0] = np.eye(3)
    centre[:, 0] = 0.0
    for i in range(n_rings - 1):
        tangent = (frame_rot[:, i] @ half[:, i])[:, :, 2]
        centre[:, i + 1] = centre[:, i] + tangent * ds[i]
        frame_rot[:, i + 1] = frame_rot[:, i] @ steps[:, i]

    theta = 2 * np.pi * np.arange(n_around) / n_around
    ring = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], -1)   # (n, 3)
    taper = BASE_RADIUS * (1.0 - 0.78 * u)
    ridges = 1.0 + 0.035 * np.sin(2 * np.pi * 26 * u)[:, None]
    suckers = 1.0 + 0.06 * np.clip(np.cos(theta - np.pi), 0, None) ** 8 * (
        0.5 + 0.5 * np.cos(2 * np.pi * 18 * u)[:, None]) ** 2
    radius = taper[:, None] * ridges * suckers                                   # (rings, n)
    local = radius[:, :, None] * ring[None]                                     # (rings, n, 3)
    body = centre[:, :, None, :] + np.einsum("trij,rnj->trni", frame_rot, local)

    r_end = taper[-1]
    phi = (np.pi / 2) * np.arange(1, n_cap + 1) / (n_cap + 1)
    cap_local = (r_end * np.cos(phi))[:, None, None] * ring[None]
    cap_local[:, :, 2] = (r_end * np.sin(phi))[:, None]
    tip_local = np.array([0.0, 0.0, r_end])
    end_rot, end_centre = frame_rot[:, -1], centre[:, -1]
    cap = end_centre[:, None, None, :] + np.einsum("tij,cnj->tcni", end_rot, cap_local)
    tip = end_centre + np.einsum("tij,j->ti", end_rot, tip_local)

    positions = np.concatenate([
        body.reshape(n_frames, -1, 3),
        cap.reshape(n_frames, -1, 3),
        tip[:, None, :],
    ], axis=1)

    n_loops = n_rings + n_cap
    i = np.arange(n_loops - 1)[:, None]
    j = np.arange(n_around)[None, :]
    a = i * n_around + j
    b = i * n_around + (j + 1) % n_around
    c, d = b + n_around, a + n_around
    quads = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
    last = (n_loops - 1) * n_around + np.arange(n_around)
    tip_index = n_loops * n_around
    fan = np.stack([last, (last - last[0] + 1) % n_around + last[0],
                    np.full(n_around, tip_index)], -1)
    faces = np.concatenate([quads, fan]).astype(np.int64)
    return MeshSequence(positions.astype(np.float32), faces, fps=DEFAULT_FPS, name="tentacle")
