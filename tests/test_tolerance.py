"""Lossy coding with a tolerance (``EncodeOptions.max_error``, ``--max-error``).

The property under test is the promise itself, checked on what two independent
decoders return: every decoded coordinate (x, y, z separately) lies within E of the
input, as float32 values compared in binary64.  The spec-literal reference decoder
(conformance/reference) shares no code with meshseq_format, so the closed loop
cannot agree with the library's decoder by sharing a mistake.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import meshseq_converters
import meshseq_format as ms
from meshseq.cli import main
from meshseq_conformance.reference import decode as ref_decode
from meshseq_format.connectivity_encoder import encode_connectivity
from meshseq_format.errors import EncodingError, InvalidOptionsError
from meshseq_format.inter import MODE_NAMES, first_stage, inter_encode, mode_residuals
from meshseq_format.intra import intra_encode, intra_reconstruct
from meshseq_format.options import EncodeOptions
from meshseq_format.quantize import Grid
from meshseq_format.topology import build_topology
from meshseq_format.weight_search import choose_weights

from .conftest import shared_path


def _wave(n: int = 12, frames: int = 12, seed: int = 0, noise: float = 0.01) -> ms.MeshSequence:
    """An n x n grid sheet under a travelling wave, a drift and float32 noise."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    index = np.arange(n * n).reshape(n, n)
    a, b, c, d = (index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, :-1].ravel(),
                  index[1:, 1:].ravel())
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    positions = []
    for t in range(frames):
        z = 0.6 * np.sin(0.5 * x + 0.4 * t) * np.cos(0.3 * y - 0.2 * t)
        frame = np.stack([x + 0.05 * t, y, z], -1).reshape(-1, 3) + rng.normal(0, noise, (n * n, 3))
        positions.append(frame)
    return ms.MeshSequence(np.asarray(positions, dtype=np.float32), faces)


def _worst(original: ms.MeshSequence, positions: np.ndarray) -> float:
    """The largest per-coordinate difference, in binary64."""
    return float(np.abs(np.asarray(positions, dtype=np.float64) - original.positions.astype(np.float64)).max())


def _check_within(seq: ms.MeshSequence, options: EncodeOptions) -> bytes:
    """Encode; both decoders give every coordinate within max_error; return the stream."""
    data = ms.encode(seq, options)
    decoded = ms.decode(data)
    assert decoded.positions.dtype == np.float32
    assert _worst(seq, decoded.positions) <= options.max_error
    reference = ref_decode(data)
    ref_positions = np.array(reference["float_frames"], dtype=np.float32)
    assert np.array_equal(ref_positions, decoded.positions)
    return data


@pytest.mark.parametrize("fraction", [2.0 ** -4, 2.0 ** -8, 2.0 ** -12])
def test_synthetic_every_coordinate_within_the_tolerance(fraction):
    seq = _wave()
    _check_within(seq, EncodeOptions(max_error=fraction * 11))


@pytest.mark.parametrize("error_prediction", ["cost", *MODE_NAMES])
def test_every_mode_and_key_frames_stay_within_the_tolerance(error_prediction):
    """Fixed temporal and spatial error prediction, reference frames and key frames:
    each prediction the decoder makes from decoded values, the closed loop reproduces."""
    seq = _wave(frames=14, seed=1)
    options = EncodeOptions(max_error=0.02, error_prediction=error_prediction, keyframe_interval=5)
    data = _check_within(seq, options)
    if error_prediction != "cost":
        used = {name for name, count in ms.inspect(data)["modes"].items() if count}
        assert used == {error_prediction}


def test_repeated_poses_take_reference_frames_decoded_within_the_tolerance():
    """A cycle of poses played three times: the 1.1 reference bases (decoded frames in
    the closed loop) are chosen by cost as without a tolerance, and every coordinate
    still decodes within E."""
    cycle = _wave(frames=6, seed=7)
    seq = ms.MeshSequence(np.concatenate([cycle.positions] * 3), cycle.faces)
    data = _check_within(seq, EncodeOptions(max_error=0.01))
    assert ms.inspect(data)["bases"]["reference"] >= 6


def test_a_tolerance_costs_no_more_than_the_grid_of_the_same_worst_error():
    """With E at the lossless grid's worst error (half its step): on a moving sheet whose
    noise leaves the dead zone nothing, the tolerance's grid trial falls back to about
    the plain grid (ratio 1.05: a step 5 % finer, some 2 % more bytes); on a still pose
    with jitter within E the dead zone halves the stream."""
    moving = _wave(n=16, frames=20, seed=2)
    lossless = ms.encode(moving, EncodeOptions(bits=10))
    lossy = _check_within(moving, EncodeOptions(max_error=ms.inspect(lossless)["step"] / 2))
    assert len(lossy) <= 1.03 * len(lossless)
    pose = _wave(n=16, frames=1, noise=0.0).positions
    half_step = ms.inspect(ms.encode(ms.MeshSequence(pose, moving.faces), EncodeOptions(bits=10)))["step"] / 2
    jitter = np.random.default_rng(6).uniform(-0.3 * half_step, 0.3 * half_step, (20, *pose.shape[1:]))
    still = ms.MeshSequence((pose + jitter).astype(np.float32), moving.faces)
    lossless = ms.encode(still, EncodeOptions(bits=10))
    assert ms.inspect(lossless)["step"] / 2 >= 0.9 * half_step
    assert len(_check_within(still, EncodeOptions(max_error=half_step))) < 0.6 * len(lossless)


@pytest.mark.parametrize("times", [10, 1e35])
def test_a_tolerance_beyond_the_extent(times):
    """E larger than the data: every vertex may collapse, and still lies within E (with
    E near the float32 limit too: the grid then takes the coarsest step decoders accept)."""
    seq = _wave(n=6, frames=5)
    extent = float(np.ptp(seq.positions.astype(np.float64), axis=(0, 1)).max())
    _check_within(seq, EncodeOptions(max_error=times * extent))


def test_a_static_sequence_codes_its_inter_frames_as_zeros():
    """Inside the dead zone nothing moves: every inter residual is 0, so the frames after
    the first cost almost nothing, and they decode to the key frame."""
    still = _wave(frames=1)
    seq = ms.MeshSequence(np.repeat(still.positions, 30, axis=0), still.faces)
    data = _check_within(seq, EncodeOptions(max_error=0.01))
    decoded = ms.decode(data).positions
    assert all(np.array_equal(frame, decoded[0]) for frame in decoded)
    one_frame = ms.encode(still, EncodeOptions(max_error=0.01))
    assert len(data) - len(one_frame) < 29 * 20


def test_re_encoding_the_decoded_sequence_stays_within_the_tolerance_of_it():
    seq = _wave(frames=10, seed=3)
    options = EncodeOptions(max_error=0.03)
    decoded = ms.decode(_check_within(seq, options))
    _check_within(decoded, options)


@pytest.mark.parametrize("bad", [0, 0.0, -1e-3, math.nan, math.inf, -math.inf, True, "0.1"])
def test_bad_tolerances_are_refused_by_the_options(bad):
    with pytest.raises(InvalidOptionsError, match="max_error must be a finite number above 0"):
        EncodeOptions(max_error=bad)


def test_bits_and_a_tolerance_are_exclusive():
    with pytest.raises(InvalidOptionsError, match="not both"):
        EncodeOptions(bits=12, max_error=0.1)
    # replace() on the default options keeps bits unset, so a tolerance can be added to them
    assert dataclasses.replace(EncodeOptions(), max_error=0.1).max_error == 0.1


@pytest.mark.parametrize("value", ["0", "-0.5", "nan"])
def test_cli_refuses_a_bad_tolerance_in_one_line(tmp_path, capsys, value):
    source = tmp_path / "wave.npz"
    meshseq_converters.save(_wave(n=4, frames=2), source)
    output = tmp_path / "out.msq"
    assert main(["encode", str(source), "-o", str(output), f"--max-error={value}"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"meshseq: error: max_error must be a finite number above 0, got {float(value)!r}"
    assert not output.exists()


def test_cli_encodes_within_the_tolerance(tmp_path, capsys):
    seq = _wave(n=8, frames=6)
    source, output = tmp_path / "wave.npz", tmp_path / "out.msq"
    meshseq_converters.save(seq, source)
    assert main(["encode", str(source), "-o", str(output), "--max-error", "0.05"]) == 0
    assert "max error 0.05" in capsys.readouterr().out
    assert _worst(seq, ms.read(output).positions) <= 0.05


def test_batch_takes_the_tolerance_like_every_encoder_option(tmp_path):
    seq = _wave(n=8, frames=6)
    (tmp_path / "src").mkdir()
    meshseq_converters.save(seq, tmp_path / "src" / "wave.npz")
    assert main(["batch", str(tmp_path / "src"), "-o", str(tmp_path / "out"), "--max-error", "0.02",
                 "--jobs", "1"]) == 0
    assert _worst(seq, ms.read(tmp_path / "out" / "wave.msq").positions) <= 0.02


def test_a_tolerance_too_fine_for_the_coordinate_limit_is_an_encoding_error():
    """E = 1e-10 on a unit triangle asks for about 10^10 steps: beyond the 2^30 limit."""
    seq = ms.MeshSequence(np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=np.float32), np.array([[0, 1, 2]]))
    with pytest.raises(EncodingError, match="larger --max-error"):
        ms.encode(seq, EncodeOptions(max_error=1e-10))


def test_tolerance_bounds_are_exactly_the_grid_values_within_e():
    """lo..hi against a brute-force scan of the grid values near each coordinate."""
    rng = np.random.default_rng(4)
    x = rng.uniform(-3, 5, (200, 3)).astype(np.float32)
    grid = Grid.for_tolerance(x, 0.0123, 1.5)
    lo, hi = grid.tolerance_bounds(x, 0.0123)
    centre = grid.quantize(x)
    for offset in range(-6, 7):
        q = centre + offset
        within = np.abs(grid.dequantize(q).astype(np.float64) - x.astype(np.float64)) <= 0.0123
        assert np.array_equal(within, (lo <= q) & (q <= hi))


def test_the_closed_loop_without_a_tolerance_is_the_open_loop_encoder():
    """lo = hi = q: the closed loop gives the lossless residuals that the open-loop
    formulas (first_stage, mode_residuals) give, and reconstructs q (the key frame's
    residuals decode to q: intra prediction has one implementation, the kernel itself)."""
    seq = _wave(frames=2, seed=5)
    conn = encode_connectivity(seq.faces, seq.n_vertices, False)[1]
    topo = build_topology(conn.faces, conn.order)
    grid = Grid.for_frame(seq.positions[0], 10)
    q = np.stack([grid.quantize(frame[conn.order]) for frame in seq.positions])
    w_flat = choose_weights(q, topo, "fitted").per_neighbour(topo)
    residuals, q0 = intra_encode(q[0], q[0], topo)
    assert np.array_equal(q0, q[0]) and np.array_equal(intra_reconstruct(residuals, topo), q[0])
    motion = q[1] - q[0]
    errors = motion - first_stage(motion, topo, w_flat)
    previous = np.roll(errors, 1, axis=0)
    for mode, expected in enumerate(mode_residuals(errors, previous, topo)):
        r, q1, e = inter_encode(q[1], q[1], mode, q[0], previous, topo, w_flat)
        assert np.array_equal(q1, q[1]) and np.array_equal(e, errors) and np.array_equal(r, expected)


def _real(relative: str, frames: int, fraction: float) -> None:
    seq = meshseq_converters.load(shared_path(relative))
    seq = dataclasses.replace(seq, positions=seq.positions[:frames], times=None) if seq.n_frames > frames else seq
    extent = float(np.ptp(seq.positions[0].astype(np.float64), axis=0).max())
    _check_within(seq, EncodeOptions(max_error=fraction * extent))


@pytest.mark.parametrize("fraction", [2.0 ** -9, 2.0 ** -12])
def test_samba_every_coordinate_within_the_tolerance(fraction):
    _real("seq/samba/samba.obj.tar.xz", 12, fraction)


@pytest.mark.parametrize("fraction", [2.0 ** -9, 2.0 ** -12])
def test_cesium_man_every_coordinate_within_the_tolerance(fraction):
    _real("gltf/CesiumMan/CesiumMan.glb", 16, fraction)
