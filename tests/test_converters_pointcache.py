"""PC2 and MDD point caches: byte layouts packed by hand with ``struct`` (both
directions), bit-exact write-read round trips, the base mesh's faces and sub-meshes,
and one clear error per malformed file."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import meshseq_converters
from meshseq_format.errors import InputFormatError, InvalidOptionsError
from meshseq_format.model import MeshSequence

from .test_converters_obj_npz import random_sequence, same_bits

# One quad (4 vertices, 2 triangles) as the base mesh; two frames of it.
BASE_OBJ = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"
FRAMES = np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]],
                   [[0.5, 0, 0.25], [1.5, 0, -0.125], [1.5, 1, 3.0], [0.5, 1, -7.5]]], np.float32)


@pytest.fixture
def base(tmp_path: Path) -> Path:
    path = tmp_path / "base.obj"
    path.write_text(BASE_OBJ)
    return path


def pc2_bytes(frames: np.ndarray, start: float = 0.0, rate: float = 1.0) -> bytes:
    """PC2 as its documentation describes it, written field by field."""
    samples, points, _ = frames.shape
    out = struct.pack("<12s", b"POINTCACHE2\0") + struct.pack("<i", 1) + struct.pack("<i", points)
    out += struct.pack("<f", start) + struct.pack("<f", rate) + struct.pack("<i", samples)
    for value in frames.ravel().tolist():
        out += struct.pack("<f", value)
    return out


def mdd_bytes(frames: np.ndarray, times: list[float], rest_frame: bool = False) -> bytes:
    """MDD, big-endian: counts, times, (Blender's rest frame,) frames."""
    count, points, _ = frames.shape
    out = struct.pack(">i", count) + struct.pack(">i", points)
    out += b"".join(struct.pack(">f", t) for t in times)
    blocks = ([frames[0]] if rest_frame else []) + list(frames)
    for block in blocks:
        for value in block.ravel().tolist():
            out += struct.pack(">f", value)
    return out


# ---------------------------------------------------------------- reading hand-made files

def test_hand_made_pc2_on_an_obj_base(tmp_path, base):
    cache = tmp_path / "anim.pc2"
    cache.write_bytes(pc2_bytes(FRAMES))
    seq = meshseq_converters.load(cache, base=base)
    assert same_bits(seq.positions, FRAMES)
    assert seq.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert (seq.fps, seq.times, seq.name) == (30.0, None, "anim")


def test_pc2_start_frame_and_sample_rate_count_scene_frames(tmp_path, base):
    cache = tmp_path / "late.pc2"
    cache.write_bytes(pc2_bytes(FRAMES, start=10.0, rate=2.0))
    seq = meshseq_converters.load(cache, base=base, fps=24)
    # samples every 2 scene frames of 1/24 s, the first at scene frame 10
    assert seq.fps == 12.0
    np.testing.assert_allclose(seq.frame_times(), [10 / 24, 12 / 24])


@pytest.mark.parametrize("rest_frame", [False, True])
def test_hand_made_mdd_with_and_without_blenders_rest_frame(tmp_path, base, rest_frame):
    cache = tmp_path / "anim.mdd"
    cache.write_bytes(mdd_bytes(FRAMES, [0.0, 1 / 24], rest_frame))
    seq = meshseq_converters.load(cache, base=base)
    assert same_bits(seq.positions, FRAMES)
    assert (seq.fps, seq.times) == (24.0, None)


def test_mdd_times_irregular_kept_and_zero_times_ignored(tmp_path, base):
    frames = np.stack([FRAMES[0], FRAMES[1], FRAMES[0]])
    cache = tmp_path / "irregular.mdd"
    cache.write_bytes(mdd_bytes(frames, [0.5, 0.75, 1.5]))
    seq = meshseq_converters.load(cache, base=base)
    assert seq.times.tolist() == [0.5, 0.75, 1.5]
    cache.write_bytes(mdd_bytes(frames, [0.0, 0.0, 0.0]))
    seq = meshseq_converters.load(cache, base=base)
    assert (seq.fps, seq.times) == (30.0, None)
    assert meshseq_converters.load(cache, base=base, fps=50).fps == 50.0


# ---------------------------------------------------------------- writing

def test_written_pc2_and_mdd_bytes_match_the_layouts(tmp_path):
    seq = MeshSequence(FRAMES, [[0, 1, 2], [0, 2, 3]], fps=24)
    meshseq_converters.save(seq, tmp_path / "out.pc2")
    meshseq_converters.save(seq, tmp_path / "out.mdd")
    assert (tmp_path / "out.pc2").read_bytes() == pc2_bytes(FRAMES)
    assert (tmp_path / "out.mdd").read_bytes() == mdd_bytes(FRAMES, [0.0, np.float32(1 / 24)])


@pytest.mark.parametrize("suffix", [".pc2", ".mdd"])
def test_write_read_round_trip_is_bit_exact(tmp_path, suffix):
    seq = random_sequence(frames=4, vertices=50)
    path = tmp_path / f"rand{suffix}"
    meshseq_converters.save(seq, path)
    back = meshseq_converters.load(path, base=seq, fps=None if suffix == ".mdd" else seq.fps)
    assert same_bits(back.positions, seq.positions)
    assert np.array_equal(back.faces, seq.faces)
    assert back.fps == seq.fps == 12.5 and back.times is None


@pytest.mark.parametrize("suffix", [".pc2", ".mdd"])
def test_times_of_a_late_start_survive(tmp_path, suffix):
    seq = MeshSequence(FRAMES, [[0, 1, 2]], fps=30, times=[2.0, 2.0 + 1 / 30])
    meshseq_converters.save(seq, tmp_path / f"late{suffix}")
    back = meshseq_converters.load(tmp_path / f"late{suffix}", base=seq)
    np.testing.assert_allclose(back.frame_times(), seq.frame_times(), rtol=1e-6)


def test_gltf_base_gives_faces_and_submeshes(tmp_path, shared):
    asset = shared("gltf/BoxAnimated/BoxAnimated.glb")
    seq = meshseq_converters.load(asset)
    meshseq_converters.save(seq, tmp_path / "box.mdd")
    back = meshseq_converters.load(tmp_path / "box.mdd", base=asset, fps=seq.fps)
    assert same_bits(back.positions, seq.positions)
    assert np.array_equal(back.faces, seq.faces)
    assert back.submeshes == seq.submeshes and len(seq.submeshes) == 2


# ---------------------------------------------------------------- errors

def test_point_count_must_match_the_base(tmp_path, base):
    cache = tmp_path / "three.pc2"
    cache.write_bytes(pc2_bytes(FRAMES[:, :3]))
    with pytest.raises(InputFormatError, match=r"three\.pc2: the cache has 3 points but the base mesh "
                                               r".*base\.obj has 4 vertices"):
        meshseq_converters.load(cache, base=base)


@pytest.mark.parametrize("name, mutate, words", [
    ("short.pc2", lambda b: b[:20], "truncated PC2 header"),
    ("cut.pc2", lambda b: b[:-4],
     r"truncated: the header's 2 samples x 4 points need 96 bytes of points, the file has 92"),
    ("long.pc2", lambda b: b + b"\0" * 12, "12 bytes too long"),
    ("count.pc2", lambda b: b[:28] + struct.pack("<i", 3) + b[32:], "truncated: the header's 3 samples"),
    ("zero.pc2", lambda b: b[:16] + struct.pack("<i", 0) + b[20:], "header says 2 samples of 0 points"),
    ("sig.pc2", lambda b: b"POINTCACHE3\0" + b[12:], "not a PC2 file"),
    ("ver.pc2", lambda b: b[:12] + struct.pack("<i", 2) + b[16:], "PC2 version 2"),
    ("rate.pc2", lambda b: b[:24] + struct.pack("<f", 0.0) + b[28:], "sampleRate positive"),
    ("nan.pc2", lambda b: b[:32] + struct.pack("<f", float("nan")) + b[36:], "NaN"),
])
def test_bad_pc2_files(tmp_path, base, name, mutate, words):
    cache = tmp_path / name
    cache.write_bytes(mutate(pc2_bytes(FRAMES)))
    with pytest.raises(InputFormatError, match=rf"{name}: .*{words}"):
        meshseq_converters.load(cache, base=base)


@pytest.mark.parametrize("name, mutate, words", [
    ("short.mdd", lambda b: b[:5], "truncated MDD header"),
    ("times.mdd", lambda b: struct.pack(">ii", 1000, 4) + b[8:], "1000 frame times need 4000 bytes"),
    ("cut.mdd", lambda b: b[:-1], "truncated: the header's 2 frames x 4 points"),
    ("count.mdd", lambda b: struct.pack(">ii", -1, 4) + b[8:], "-1 frames of 4 points"),
])
def test_bad_mdd_files(tmp_path, base, name, mutate, words):
    cache = tmp_path / name
    cache.write_bytes(mutate(mdd_bytes(FRAMES, [0.0, 0.04])))
    with pytest.raises(InputFormatError, match=rf"{name}: .*{words}"):
        meshseq_converters.load(cache, base=base)


def test_base_is_required_for_caches_and_refused_elsewhere(tmp_path, base):
    cache = tmp_path / "anim.pc2"
    cache.write_bytes(pc2_bytes(FRAMES))
    with pytest.raises(InvalidOptionsError, match="anim.pc2: a point cache has no faces"):
        meshseq_converters.load(cache)
    with pytest.raises(InvalidOptionsError, match=r"base.obj: option\(s\) base do not apply to obj input"):
        meshseq_converters.load(base, base=base)
    with pytest.raises(InvalidOptionsError, match=r"base.obj: option\(s\) node do not apply to obj input"):
        meshseq_converters.load(cache, base=base, node="x")
    with pytest.raises(InputFormatError, match="missing.obj: no such file"):
        meshseq_converters.load(cache, base=tmp_path / "missing.obj")


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    seq = MeshSequence(FRAMES, [[0, 1, 2]])

    def fail(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.replace", fail)
    with pytest.raises(OSError):
        meshseq_converters.save(seq, tmp_path / "half.pc2")
    assert list(tmp_path.iterdir()) == []
