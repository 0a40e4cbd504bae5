"""Whole-stream behaviour: round trips, idempotence, key frames, seeking, hostile input."""

from __future__ import annotations

import struct
import zlib
from functools import lru_cache

import numpy as np
import pytest
import trimesh

import meshseq_format as ms
from meshseq_format import container
from meshseq_format.bytesio import ByteReader, ByteWriter
from meshseq_format.decoder import StreamDecoder
from meshseq_format.residuals import ADAPTIVE
from meshseq_format.temporal import EXTRAPOLATION, LOWRANK, REFERENCE, FrameMode

from .conftest import PROJECT_ROOT, shared_path
from .helpers import canonical_faces


def wave_sequence(frames: int = 12, subdivisions: int = 2, seed: int = 0) -> ms.MeshSequence:
    """A sphere whose surface waves smoothly, with a little noise: small but realistic."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    base = np.asarray(sphere.vertices, dtype=np.float64)
    rng = np.random.default_rng(seed)
    t = np.arange(frames)[:, None, None]
    wave = 0.1 * np.sin(3 * base[None, :, [1]] + 0.4 * t) * base[None]
    positions = base[None] + wave + rng.normal(0, 1e-4, size=(frames,) + base.shape)
    return ms.MeshSequence(positions.astype(np.float32), np.asarray(sphere.faces), fps=24)


def assert_on_grid(original: ms.MeshSequence, decoded: ms.MeshSequence, data: bytes) -> None:
    info = ms.inspect(data)
    step = info["step"]
    assert decoded.positions.shape == original.positions.shape
    error = np.abs(decoded.positions.astype(np.float64) - original.positions.astype(np.float64))
    # half a step on the grid, plus the float32 rounding of the output coordinate.
    ulp = np.spacing(np.abs(original.positions).astype(np.float32)).astype(np.float64)
    assert np.all(error <= step / 2 + ulp)


@lru_cache(maxsize=1)
def samba() -> ms.MeshSequence:
    import meshseq_converters
    return meshseq_converters.load(shared_path("seq/samba/samba.obj.tar.xz"))


def test_round_trip_keeps_vertices_faces_and_grid():
    seq = wave_sequence()
    data = ms.encode(seq)
    out = ms.decode(data)
    assert_on_grid(seq, out, data)
    assert canonical_faces(out.faces) == canonical_faces(seq.faces)
    assert out.fps == seq.fps


def test_fast_effort_round_trips_and_uses_none_of_the_tools():
    """effort="fast" gives the 1.0 stream of uniform weights and no error prediction
    (plus section 16's coding, its one 1.2 element), on the grid and idempotent."""
    seq = wave_sequence(frames=16)
    data = ms.encode(seq, ms.EncodeOptions(effort="fast"))
    out = ms.decode(data)
    assert_on_grid(seq, out, data)
    info = ms.inspect(data)
    inter = seq.n_frames - 1
    assert info["modes"]["none"] == info["bases"]["previous"] == info["first_stages"]["linear"] == inter
    assert info["residual_coding"] == "adaptive" and info["references"] is None
    assert "SHAP" not in {c["type"] for c in info["chunks"]}
    assert ms.encode(out, ms.EncodeOptions(effort="fast")) == data
    assert data == ms.encode(seq, ms.EncodeOptions(references=1, extrapolation=False, rotation=False, low_rank=False,
                                                   error_prediction="none", weights="uniform",
                                                   residual_coding="adaptive"))
    assert ms.encode(seq, ms.EncodeOptions(effort="fast", error_prediction="temporal")) != data
    with pytest.raises(ms.InvalidOptionsError, match="effort"):
        ms.EncodeOptions(effort="slow")


def test_samba_round_trip_on_the_grid_and_snr_as_the_grid_implies():
    seq = samba()
    assert seq.positions.shape == (175, 9971, 3)
    data = ms.encode(seq, ms.EncodeOptions(bits=12))
    out = ms.decode(data)
    assert_on_grid(seq, out, data)
    assert canonical_faces(out.faces) == canonical_faces(seq.faces)
    # Uniform rounding error on the grid: per coordinate variance step^2 / 12.
    step = ms.inspect(data)["step"]
    noise = np.sum((out.positions.astype(np.float64) - seq.positions) ** 2)
    expected = seq.positions.size * step ** 2 / 12
    assert 0.8 < noise / expected < 1.2
    bpvf = 8 * len(data) / (seq.n_vertices * seq.n_frames)
    assert bpvf < 13.7 / 2  # well below xz on quantised deltas (13.7 bpvf on this machine)


def test_reencoding_the_decoded_sequence_gives_the_identical_stream():
    seq = wave_sequence(seed=1)
    for options in (ms.EncodeOptions(), ms.EncodeOptions(bits=7, keyframe_interval=4, weights="fitted"),
                    ms.EncodeOptions(bits=16, keep_face_order=True, error_prediction="temporal")):
        data = ms.encode(seq, options)
        assert ms.encode(ms.decode(data), options) == data


def test_decoding_is_deterministic():
    data = ms.encode(wave_sequence(seed=2))
    assert ms.decode(data).positions.tobytes() == ms.decode(data).positions.tobytes()


def test_keep_face_order_reproduces_the_index_buffer_exactly():
    seq = wave_sequence()
    faces = np.random.default_rng(3).permutation(seq.faces)
    faces = np.roll(faces, 1, axis=1)
    seq = ms.MeshSequence(seq.positions, faces)
    out = ms.decode(ms.encode(seq, ms.EncodeOptions(keep_face_order=True)))
    assert np.array_equal(out.faces, faces)


@pytest.mark.parametrize("mode", ["none", "temporal", "spatial", "thresholds", "cost"])
def test_each_error_prediction_mode_round_trips_and_is_recorded(mode):
    seq = wave_sequence(frames=8)
    data = ms.encode(seq, ms.EncodeOptions(error_prediction=mode))
    assert_on_grid(seq, ms.decode(data), data)
    modes = ms.inspect(data)["modes"]
    assert sum(modes.values()) == seq.n_frames - 1
    if mode in ("none", "temporal", "spatial"):
        assert modes[mode] == seq.n_frames - 1


def test_cost_choice_is_never_worse_than_any_fixed_mode():
    seq = wave_sequence(frames=10, seed=4)
    sizes = {m: len(ms.encode(seq, ms.EncodeOptions(bits=16, error_prediction=m)))
             for m in ("none", "temporal", "spatial", "cost")}
    assert sizes["cost"] <= min(sizes["none"], sizes["temporal"], sizes["spatial"]) * 1.01


def test_forced_frame_modes_are_written_as_given_and_decode():
    seq = wave_sequence(frames=12)
    # key frames 0, 5, 10: inter frames 1-4, 6-9, 11
    forced = [FrameMode(1), FrameMode(2, EXTRAPOLATION), FrameMode(0, REFERENCE, 3), FrameMode(1, REFERENCE, 2),
              FrameMode(2), FrameMode(0, REFERENCE, 2), FrameMode(1, EXTRAPOLATION), FrameMode(0), FrameMode(2)]
    data = ms.encode(seq, ms.EncodeOptions(keyframe_interval=5), frame_modes=forced)
    assert_on_grid(seq, ms.decode(data), data)
    with StreamDecoder(data) as decoder:
        written = [m for s in range(3) for m in decoder.segment_modes(s)]
    assert [(m.error_mode, m.base) + ((m.distance,) if m.base == REFERENCE else ()) for m in written] == \
        [(m.error_mode, m.base) + ((m.distance,) if m.base == REFERENCE else ()) for m in forced]


@pytest.mark.parametrize("forced", [
    [FrameMode(0)] * 4,                                           # five inter frames
    [FrameMode(0), FrameMode(0, REFERENCE, 3)] + [FrameMode(0)] * 3,   # 3 back from inter frame 2
    [FrameMode(0, EXTRAPOLATION)] + [FrameMode(0)] * 4,               # extrapolation needs two frames back
    [FrameMode(3)] + [FrameMode(0)] * 4,                              # no error mode 3
    [0] * 5,                                                     # not FrameModes
])
def test_frame_modes_a_decoder_would_refuse_are_refused(forced):
    with pytest.raises(ms.InvalidOptionsError):
        ms.encode(wave_sequence(frames=6), frame_modes=forced)


def test_frames_leaving_the_first_frames_box_still_code_exactly():
    seq = wave_sequence(frames=6)
    moved = seq.positions.copy()
    moved[3:] += np.float32(25.0)  # far outside frame 0's box: large motion vectors (escapes)
    moved[4, 7] = -40.0            # one vertex jumps far away
    seq = ms.MeshSequence(moved, seq.faces)
    data = ms.encode(seq, ms.EncodeOptions(bits=14))
    assert_on_grid(seq, ms.decode(data), data)


def test_key_frames_make_segments_and_seeking_matches_full_decoding():
    seq = wave_sequence(frames=23)
    data = ms.encode(seq, ms.EncodeOptions(keyframe_interval=5))
    info = ms.inspect(data)
    assert info["segments"] == 5 and info["keyframe_interval"] == 5
    assert [c["type"] for c in info["chunks"]].count("SEGM") == 5
    full = ms.decode(data).positions
    decoder = StreamDecoder(data)
    for start, stop in [(0, 23), (7, 9), (10, 11), (22, 23), (4, 16)]:
        frames = np.stack(list(decoder.iter_frames(start, stop)))
        assert np.array_equal(frames, full[start:stop])


def test_iter_frames_streams_from_a_file(tmp_path):
    seq = wave_sequence(frames=9)
    path = tmp_path / "wave.msq"
    size = ms.write(path, seq, ms.EncodeOptions(keyframe_interval=4))
    assert path.stat().st_size == size
    frames = list(ms.iter_frames(path))
    assert len(frames) == 9 and frames[0].dtype == np.float32
    assert np.array_equal(np.stack(frames), ms.read(path).positions)
    assert np.array_equal(np.stack(list(ms.iter_frames(path, 5, 7))), ms.read(path).positions[5:7])


def test_meshes_of_every_kind_round_trip():
    """Boundaries, several components, non-manifold parts, isolated and degenerate."""
    grid = trimesh.creation.box().subdivide()
    faces = np.asarray(grid.faces)
    n = len(grid.vertices)
    extra = np.array([[0, 1, n], [0, 1, n + 1], [2, 2, 3], [4, 5, 6], [4, 5, 6]])  # fin edge, degenerate, duplicate
    faces = np.concatenate([faces[5:], extra])  # a hole where five faces were
    verts = np.concatenate([grid.vertices, [[2, 2, 2], [3, 3, 3], [9, 9, 9]]])  # last one isolated
    frames = np.stack([verts * (1 + 0.05 * t) for t in range(4)]).astype(np.float32)
    seq = ms.MeshSequence(frames, faces)
    data = ms.encode(seq)
    out = ms.decode(data)
    assert_on_grid(seq, out, data)
    assert canonical_faces(out.faces) == canonical_faces(faces)


def test_one_frame_one_triangle_and_one_vertex():
    tri = ms.MeshSequence(np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=np.float32), [[0, 1, 2]])
    data = ms.encode(tri)
    assert np.array_equal(ms.decode(data).positions, tri.positions)
    point = ms.MeshSequence(np.array([[[1.5, -2, 3]], [[1.5, -2, 4]]], dtype=np.float32), np.zeros((0, 3)))
    out = ms.decode(ms.encode(point))
    assert_on_grid(point, out, ms.encode(point))


def test_sub_meshes_and_name_travel():
    seq = wave_sequence(frames=3)
    half = seq.n_faces // 2
    subs = (ms.SubMesh("a", 0, seq.n_vertices, 0, half), ms.SubMesh("b", 0, seq.n_vertices, half, seq.n_faces - half))
    seq = ms.MeshSequence(seq.positions, seq.faces, name="wave", submeshes=subs)
    out = ms.decode(ms.encode(seq))
    assert out.name == "wave"
    assert [s.name for s in out.submeshes] == ["a", "b"]
    for before, after in zip(subs, out.submeshes):
        assert canonical_faces(seq.faces[before.face_start:before.face_start + before.face_count]) == \
            canonical_faces(out.faces[after.face_start:after.face_start + after.face_count])


# ---------------------------------------------------------------- golden stream

GOLDEN = PROJECT_ROOT / "tests" / "golden" / "grid6x6-bits10-key3.1.0.msq"
#: The 1.0 golden: the encoder with the 1.1 and 1.2 tools off writes 1.0 streams.
GOLDEN_OPTIONS = ms.EncodeOptions(bits=10, keyframe_interval=3, references=1, extrapolation=False, low_rank=False,
                                  residual_coding="plain", rotation=False)
GOLDEN_1_1 = PROJECT_ROOT / "tests" / "golden" / "grid6x6-bits10-key3.1.1.msq"
GOLDEN_1_1_OPTIONS = ms.EncodeOptions(bits=10, keyframe_interval=7, error_prediction="none", low_rank=False,
                                      residual_coding="plain", rotation=False)
#: The 1.2 golden of section 17: the 1.1 golden's input with the default options but
#: section 8's residual coding (a low-rank base).
GOLDEN_1_2 = PROJECT_ROOT / "tests" / "golden" / "grid6x6-bits10-key7.1.2.msq"
GOLDEN_1_2_OPTIONS = ms.EncodeOptions(bits=10, keyframe_interval=7, residual_coding="plain", rotation=False)
#: The 1.2 golden of section 16: the encoder's defaults, which pick the adaptive residual coding here.
GOLDEN_1_2_ADAPTIVE = PROJECT_ROOT / "tests" / "golden" / "grid6x6-bits10-key5.1.2.msq"
GOLDEN_1_2_ADAPTIVE_OPTIONS = ms.EncodeOptions(bits=10, keyframe_interval=5, rotation=False)
#: The 1.2 golden of section 15: a turning grid, section 8's coding (the rotation first stage).
GOLDEN_1_2_TURNING = PROJECT_ROOT / "tests" / "golden" / "grid6x6-bits10-turning.1.2.msq"
GOLDEN_1_2_TURNING_OPTIONS = ms.EncodeOptions(bits=10, residual_coding="plain")


def _grid6x6() -> tuple[np.ndarray, np.ndarray, list]:
    n = 6
    idx = np.arange(n * n)
    x, y = idx % n, idx // n
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            faces += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return x, y, faces


def golden_input() -> ms.MeshSequence:
    """Fixed input from integer arithmetic (exact in float32), identical on every machine."""
    x, y, faces = _grid6x6()
    frames = []
    for t in range(5):
        z = ((x * 7 + y * 3 + t * t * 5) % 11) - 5
        frames.append(np.stack([x * 10 + t, y * 10 - t, z], axis=1))
    return ms.MeshSequence(np.array(frames, dtype=np.float32) / 8, np.array(faces), fps=25, name="golden")


def golden_input_1_1() -> ms.MeshSequence:
    """The 1.1 golden's input: the same grid, a 4-frame motion (each vertex at its own
    constant velocity, so extrapolation pays) played again and again, 10 frames (so
    reference frames pay)."""
    x, y, faces = _grid6x6()
    frames = []
    for t in range(10):
        p = t % 4
        z = ((x * 7 + y * 3) % 11) - 5 + p * ((x + 2 * y) % 3)
        frames.append(np.stack([x * 10 + p * (x % 3), y * 10 - 2 * p * (y % 2), z], axis=1))
    return ms.MeshSequence(np.array(frames, dtype=np.float32) / 8, np.array(faces), fps=25, name="golden 1.1")


def golden_input_1_2_turning() -> ms.MeshSequence:
    """The 1.2 rotation golden's input: the grid, bumped as in the 1.0 golden, turning about z by
    half a turn over 11 frames (so the rotation first stage pays); coordinates rounded
    to 1/64 (exact in float32)."""
    x, y, faces = _grid6x6()
    frames = []
    for t in range(12):
        angle = np.pi * t / 11
        cx, cy = x * 10 - 25, y * 10 - 25
        z = ((x * 7 + y * 3) % 11) - 5
        turned = np.stack([np.cos(angle) * cx - np.sin(angle) * cy, np.sin(angle) * cx + np.cos(angle) * cy, z], 1)
        frames.append(np.round(turned * 8))
    return ms.MeshSequence(np.array(frames, dtype=np.float32) / 64, np.array(faces), fps=25, name="golden 1.2")


def golden_input_1_2() -> ms.MeshSequence:
    """The 1.2 golden's input: the same grid, 10 frames of drift, a wave and a
    pseudo-random jitter of up to 3 steps (noise, as captured motion has)."""
    x, y, faces = _grid6x6()
    idx = np.arange(len(x))
    frames = []
    for t in range(10):
        jitter = (idx * 7919 + t * 104729) % 7 - 3
        z = ((x * 7 + y * 3 + t * t * 5) % 11) - 5 + jitter * ((idx + t) % 3 == 0)
        frames.append(np.stack([x * 40 + 3 * t + jitter, y * 40 - 2 * t, 8 * z], axis=1))
    return ms.MeshSequence(np.array(frames, dtype=np.float32) / 8, np.array(faces), fps=25, name="golden 1.2")


def independently_quantised(seq: ms.MeshSequence, bits: int) -> np.ndarray:
    """The grid of the spec's quantisation formula (section 4), computed without the codec."""
    p = seq.positions.astype(np.float64)
    origin = p[0].min(axis=0)
    step = (p[0].max(axis=0) - origin).max() / (2 ** bits - 1)
    return np.floor((p - origin) / step + 0.5).astype(np.int64)


def test_golden_stream_decodes_to_the_independently_quantised_grid():
    """The stream written by the 1.0 encoder, kept forever: its grid is the spec's formula."""
    expected = independently_quantised(golden_input(), 10)
    grid = np.stack(list(StreamDecoder(GOLDEN.read_bytes()).iter_grid_frames()))
    assert np.array_equal(grid, expected)


def test_encoder_still_writes_the_golden_stream_byte_for_byte():
    assert ms.encode(golden_input(), GOLDEN_OPTIONS) == GOLDEN.read_bytes(), (
        "the encoder's output changed: if on purpose, bump the spec version and regenerate "
        "with `python -m tests.make_golden`")
    assert ms.encode(golden_input_1_1(), GOLDEN_1_1_OPTIONS) == GOLDEN_1_1.read_bytes(), (
        "the 1.1 encoder's output changed: if on purpose, regenerate with `python -m tests.make_golden`")
    assert ms.encode(golden_input_1_1(), GOLDEN_1_2_OPTIONS) == GOLDEN_1_2.read_bytes(), (
        "the 1.2 encoder's output changed: if on purpose, regenerate with `python -m tests.make_golden`")
    assert ms.encode(golden_input_1_2(), GOLDEN_1_2_ADAPTIVE_OPTIONS) == GOLDEN_1_2_ADAPTIVE.read_bytes(), (
        "the 1.2 encoder's output changed: if on purpose, regenerate with `python -m tests.make_golden`")


def test_golden_1_2_stream_uses_the_adaptive_residual_coding_and_decodes_to_the_quantised_grid():
    """The section 16 golden holds RESC (section 16), has two segments (the coding restarts at
    each) and decodes to the grid of the spec's quantisation formula."""
    data = GOLDEN_1_2_ADAPTIVE.read_bytes()
    decoder = StreamDecoder(data)
    assert decoder.version == (1, 2) and decoder.residual_coding == ADAPTIVE
    assert len(decoder.segment_starts) == 2
    assert np.array_equal(np.stack(list(decoder.iter_grid_frames())), independently_quantised(golden_input_1_2(), 10))
    assert ms.encode(golden_input_1_2_turning(), GOLDEN_1_2_TURNING_OPTIONS) == GOLDEN_1_2_TURNING.read_bytes(), (
        "the 1.2 encoder's output changed: if on purpose, regenerate with `python -m tests.make_golden`")


def test_golden_1_2_turning_stream_turns_and_decodes_to_the_independently_quantised_grid():
    decoder = StreamDecoder(GOLDEN_1_2_TURNING.read_bytes())
    assert decoder.version == (1, 2) and decoder.rotation
    stages = {m.first_stage for i in range(len(decoder.segment_starts)) for m in decoder.segment_modes(i)}
    assert stages - {0}
    assert np.array_equal(np.stack(list(decoder.iter_grid_frames())),
                          independently_quantised(golden_input_1_2_turning(), 10))


def test_golden_1_1_stream_decodes_to_the_independently_quantised_grid():
    """The 1.1 golden uses reference frames and extrapolation and still decodes to the
    grid of the spec's quantisation formula, computed here without the codec."""
    expected = independently_quantised(golden_input_1_1(), 10)
    decoder = StreamDecoder(GOLDEN_1_1.read_bytes())
    assert decoder.version == (1, 1) and decoder.references is not None
    bases = {m.base for i in range(len(decoder.segment_starts)) for m in decoder.segment_modes(i)}
    assert bases == {0, 1, 2}
    assert np.array_equal(np.stack(list(decoder.iter_grid_frames())), expected)


def test_golden_1_2_stream_decodes_to_the_independently_quantised_grid():
    """The 1.2 golden takes low-rank bases (SHAP, spec section 17) and still decodes to
    the grid of the spec's quantisation formula."""
    expected = independently_quantised(golden_input_1_1(), 10)
    decoder = StreamDecoder(GOLDEN_1_2.read_bytes())
    assert decoder.version == (1, 2) and decoder.shape_header is not None
    bases = {m.base for i in range(len(decoder.segment_starts)) for m in decoder.segment_modes(i)}
    assert LOWRANK in bases
    assert np.array_equal(np.stack(list(decoder.iter_grid_frames())), expected)


# ---------------------------------------------------------------- hostile input

def small_stream() -> bytes:
    return ms.encode(wave_sequence(frames=4, subdivisions=1), ms.EncodeOptions(keyframe_interval=2))


def decode_all(data: bytes) -> None:
    ms.decode(data)
    ms.inspect(data)


def test_not_a_stream_and_unknown_major_version():
    with pytest.raises(ms.NotAStreamError):
        ms.decode(b"hello world, this is not a mesh")
    with pytest.raises(ms.NotAStreamError):
        ms.decode(b"")
    data = bytearray(small_stream())
    data[8:10] = bytes([2, 0])   # major 2, minor 0
    with pytest.raises(ms.UnsupportedVersionError, match="2.0"):
        ms.decode(bytes(data))


def test_unknown_optional_chunk_is_skipped_and_unknown_required_chunk_refused():
    _, chunks = container.unpack(small_stream())
    plain = [(c.type, c.flags, bytes(c.payload)) for c in chunks]
    optional = container.pack(plain[:4] + [(b"XTRA", 0, b"future data")] + plain[4:], version=(1, 7))
    assert np.array_equal(ms.decode(optional).positions, ms.decode(small_stream()).positions)
    required = container.pack(plain[:4] + [(b"XTRA", container.FLAG_REQUIRED, b"")] + plain[4:])
    with pytest.raises(ms.UnsupportedVersionError, match="XTRA"):
        ms.decode(required)


def test_crc_mismatch_in_every_chunk_is_detected():
    data = small_stream()
    _, chunks = container.unpack(data)
    for chunk in chunks:
        if len(chunk.payload) == 0:
            continue
        broken = bytearray(data)
        broken[chunk.offset + len(chunk.payload) // 2] ^= 0x40
        with pytest.raises(ms.CorruptStreamError, match="checksum"):
            ms.decode(bytes(broken))


def test_every_truncation_raises_a_stream_error():
    data = small_stream()
    for cut in range(0, len(data), max(1, len(data) // 200)):
        with pytest.raises(ms.StreamError):
            ms.decode(data[:cut])


def recrc(chunks: list[tuple[bytes, int, bytes]]) -> bytes:
    return container.pack(chunks)


def test_hostile_counts_are_refused_before_allocation():
    _, chunks = container.unpack(small_stream())
    plain = [(c.type, c.flags, bytes(c.payload)) for c in chunks]
    head = bytearray(plain[0][2])
    for field, value in ((0, 1 << 31), (2, 1 << 31)):  # vertices, frames
        r = ByteReader(bytes(head), "test")
        counts = [r.varuint(), r.varuint(), r.varuint()]
        counts[field] = value
        w = ByteWriter()
        for c in counts:
            w.varuint(c)
        patched = w.getvalue() + bytes(r.rest())
        with pytest.raises((ms.CorruptStreamError, ms.LimitExceededError)):
            ms.decode(recrc([(plain[0][0], plain[0][1], patched)] + plain[1:]))
    # a legal-looking vertex count far beyond what the data could hold
    r = ByteReader(bytes(head), "test")
    counts = [r.varuint(), r.varuint(), r.varuint()]
    w = ByteWriter()
    for c in (1 << 25, counts[1], 1 << 20):
        w.varuint(c)
    with pytest.raises(ms.LimitExceededError):
        ms.decode(recrc([(plain[0][0], plain[0][1], w.getvalue() + bytes(r.rest()))] + plain[1:]))


def test_random_and_mutated_streams_raise_only_library_errors():
    rng = np.random.default_rng(5)
    data = small_stream()
    _, chunks = container.unpack(data)
    plain = [(c.type, c.flags, bytes(c.payload)) for c in chunks]
    for _trial in range(300):
        index = int(rng.integers(len(plain)))
        ctype, flags, payload = plain[index]
        mutated = bytearray(payload)
        for _ in range(int(rng.integers(1, 4))):
            if mutated:
                mutated[int(rng.integers(len(mutated)))] = int(rng.integers(256))
        candidate = recrc(plain[:index] + [(ctype, flags, bytes(mutated))] + plain[index + 1:])
        try:
            decode_all(candidate)
        except ms.MeshseqError:
            pass
    for _trial in range(100):
        junk = container.MAGIC + bytes(rng.integers(0, 256, size=int(rng.integers(0, 200)), dtype=np.uint8))
        with pytest.raises(ms.MeshseqError):
            decode_all(junk)


def test_chunk_table_checksum_guards_the_table():
    data = bytearray(small_stream())
    data[container.HEADER_SIZE + 5] ^= 1
    with pytest.raises(ms.CorruptStreamError, match="table"):
        ms.decode(bytes(data))
    count = struct.unpack_from("<I", data, 12)[0]
    assert zlib.crc32(bytes(data[:container.table_size(count) - 4])) != struct.unpack_from(
        "<I", data, container.table_size(count) - 4)[0]


def test_auto_weights_pick_the_cheapest_candidate():
    seq = wave_sequence(frames=10, seed=6)
    sizes = {w: len(ms.encode(seq, ms.EncodeOptions(weights=w))) for w in ("auto", "lagrange", "fitted", "uniform")}
    assert sizes["auto"] <= min(sizes["lagrange"], sizes["fitted"], sizes["uniform"]) * 1.02


def test_encoder_refuses_a_grid_that_decoders_refuse():
    """Coordinates near the float32 limit: max|origin| + 2^30 step would pass FLT_MAX,
    which spec section 3.1 makes a corrupt HEAD, so the encoder says so instead of
    writing a stream nobody decodes; just inside the bound, the stream decodes."""
    faces = np.array([[0, 1, 2]])
    huge = np.array([[[-3.0e38, 0, 0], [3.0e38, 0, 0], [0, 1, 0]]], dtype=np.float32)
    with pytest.raises(ms.EncodingError, match="float32 limit"):
        ms.encode(ms.MeshSequence(huge, faces), ms.EncodeOptions(bits=12))
    fits = np.array([[[-1.0e30, 0, 0], [1.0e30, 0, 0], [0, 1, 0]]], dtype=np.float32)
    decoded = ms.decode(ms.encode(ms.MeshSequence(fits, faces), ms.EncodeOptions(bits=12)))
    assert np.isfinite(decoded.positions).all()


# ---------------------------------------------------------------- residual coding (section 16)

def test_residual_coding_option_decides_the_resc_chunk_and_auto_keeps_the_smaller_stream():
    """"plain" never writes RESC, "adaptive" always does; "auto" writes whichever of the
    two streams (same frame modes) is smaller, and every one decodes to the same grid."""
    seq = wave_sequence(frames=6, subdivisions=2)
    streams = {coding: ms.encode(seq, ms.EncodeOptions(residual_coding=coding, references=1, extrapolation=False))
               for coding in ("plain", "adaptive", "auto")}
    versions = {coding: ms.inspect(data)["version"] for coding, data in streams.items()}
    assert versions["plain"] == "1.0" and versions["adaptive"] == "1.2"
    assert len(streams["auto"]) <= min(len(streams["plain"]), len(streams["adaptive"]))
    grids = [np.stack(list(StreamDecoder(data).iter_grid_frames())) for data in streams.values()]
    assert all(np.array_equal(grids[0], g) for g in grids[1:])
    with pytest.raises(ms.InvalidOptionsError):
        ms.EncodeOptions(residual_coding="section16")
