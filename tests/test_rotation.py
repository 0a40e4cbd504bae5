"""The spec 1.2 rotation-aware first stage (section 15): the integer arithmetic against
a hand-worked case, round trips, and the library against the spec-literal reference."""

import numpy as np
import pytest

import meshseq_format as ms
from meshseq_conformance.reference import decode as reference_decode
from meshseq_conformance.reference.rotation import turned_offsets
from meshseq_format.rotation import ADAPTIVE, ROTATION, RingRotations
from meshseq_format.temporal import FrameMode
from meshseq_format.topology import build_topology

# Rank 3's ring and neighbourhood are ranks 0, 1, 2.
FACES = np.array([(0, 1, 3), (1, 2, 3)])
Q2 = np.array([(0, 0, 0), (4, 0, 0), (0, 4, 0), (9, 9, 9)])
#: Q2 turned by 90 degrees about z; rank 3 at (1, 1, 1).
Q1 = np.array([(0, 0, 0), (0, 4, 0), (-4, 0, 0), (1, 1, 1)])


def test_turned_offset_of_a_quarter_turn_matches_the_hand_worked_value():
    # D = 3 * (1, 1, 1) - (-4, 4, 0) = (7, -1, 3).  Farthest ring pair in Q2: ranks 1, 2;
    # third point rank 0.  Q2's rows: x = (-8192, 8192, 0), y = (-8192, -8192, 0),
    # z = (0, 0, 8192), lengths 11585, 11585, 8192 (isqrt(2^27) = 11585); Q1's rows:
    # (-8192, -8192, 0), (8192, -8192, 0), (0, 0, 8192).  s = (rdiv(-65536, 11585),
    # rdiv(-49152, 11585), rdiv(24576, 8192)) = (-6, -4, 3); T = (4 - 3 + 0, 4 + 3 + 0,
    # 0 + 0 + 3) = (1, 7, 3): D turned a quarter about z.
    topo = build_topology(FACES, np.arange(4))
    rotations = RingRotations(Q2, Q1, topo)
    # rank 0 has no earlier neighbour, rank 2 a ring of two points
    assert rotations.available.tolist() == [False, True, False, True]
    assert rotations.turned[3].tolist() == [1, 7, 3]
    reference = turned_offsets(Q2.tolist(), Q1.tolist(), [[1, 2, 3], [0, 2, 3], [1, 3], [0, 1, 2]],
                               [[], [0], [1], [0, 1, 2]])
    assert reference[3] == (1, 7, 3) and reference[0] is None and reference[2] is None


def turning(n: int = 7, frames: int = 10) -> ms.MeshSequence:
    """A bumpy grid turning about z by 4 degrees per frame."""
    xs, ys = np.meshgrid(np.arange(n), np.arange(n))
    p = np.stack([xs.ravel(), ys.ravel(), 0.3 * np.sin(xs.ravel() * 1.3) * np.cos(ys.ravel())], 1) - (n - 1) / 2
    faces = [(a, a + 1, a + n) for a in range(n * n - n) if a % n < n - 1]
    faces += [(a + 1, a + n + 1, a + n) for a in range(n * n - n) if a % n < n - 1]
    out = []
    for t in range(frames):
        th = np.deg2rad(4 * t)
        turn = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
        out.append(p @ turn.T)
    return ms.MeshSequence(np.array(out, np.float32), np.array(faces))


@pytest.mark.parametrize("stage", [ROTATION, ADAPTIVE])
@pytest.mark.parametrize("error_mode", [0, 1, 2])
def test_forced_rotation_frames_round_trip_and_match_the_reference(stage, error_mode):
    seq = turning()
    modes = [FrameMode(0)] + [FrameMode(error_mode, 0, 1, stage)] * (seq.n_frames - 2)
    data = ms.encode(seq, ms.EncodeOptions(bits=12), frame_modes=modes)
    assert ms.inspect(data)["version"] == "1.2"
    decoded = ms.decode(data)
    step = ms.StreamDecoder(data).header.grid.step
    assert np.abs(decoded.positions - seq.positions).max() <= step / 2 * (1 + 1e-5) + 1e-6
    library = np.stack(list(ms.StreamDecoder(data).iter_grid_frames()))
    assert np.array_equal(library, np.array(reference_decode(data)["grid_frames"]))


def test_encoder_picks_rotation_for_a_turning_body_and_never_grows():
    seq = turning(10, 16)
    with_rotation = ms.encode(seq, ms.EncodeOptions(bits=12))
    without = ms.encode(seq, ms.EncodeOptions(bits=12, rotation=False))
    assert ms.inspect(with_rotation)["first_stages"]["linear"] < seq.n_frames - 1
    assert len(with_rotation) < len(without)
    assert ms.inspect(without)["first_stages"]["linear"] == seq.n_frames - 1


def test_rotn_without_tool_and_stage_without_two_frames_are_corrupt():
    seq = turning(frames=4)
    with pytest.raises(ms.InvalidOptionsError):
        ms.encode(seq, frame_modes=[FrameMode(0, 0, 1, ROTATION)] * 3)
