"""The spec-literal reference decoder (conformance/reference) against meshseq_format.

The reference decoder is written from spec/meshseq-1.0.md alone and shares no code
with meshseq_format; here meshseq_format only produces streams and the values to
compare with.  For every stream the two must give the same faces, the same integer
grid coordinates and the same float32 positions.
"""

from __future__ import annotations

import random
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

import meshseq_format as M
from conformance.reference import ReferenceDecodeError, decode as ref_decode
from conformance.reference.container import MAGIC, parse_container

GOLDEN = Path(__file__).resolve().parent / "golden" / "grid6x6-bits10-key3.1.0.msq"


def _icosphere():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _animate(vertices, n_frames=5, noise=0.003, seed=0):
    """Smooth motion (a wave, a rotation and a drift) plus a little noise."""
    rng = np.random.default_rng(seed)
    frames = []
    for t in range(n_frames):
        a = 0.15 * t
        rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        v = vertices @ rot.T
        v = v * (1 + 0.1 * np.sin(t * 0.7 + 3 * vertices[:, :1]))
        v = v + np.array([0.05 * t, -0.02 * t, 0.01 * t * t])
        v = v + rng.normal(scale=noise, size=v.shape)
        frames.append(v)
    return np.asarray(frames, dtype=np.float32)


def _odd_mesh():
    """An open strip (boundary), a fin on one of its edges (non-manifold edge), a
    degenerate face, a repeated face and an isolated vertex."""
    vertices = [(x, y, 0.1 * x * y) for y in range(3) for x in range(4)]      # 0..11
    faces = []
    for y in range(2):
        for x in range(3):
            a, b, c, d = y * 4 + x, y * 4 + x + 1, y * 4 + x + 5, y * 4 + x + 4
            faces += [(a, b, c), (a, c, d)]
    vertices.append((1.5, 1.0, 2.0))                                           # 12: fin tip
    faces.append((5, 6, 12))                                                   # third face on edge 5-6
    faces.append((12, 6, 5))                                                   # and a fourth, flipped
    vertices.append((3.0, 3.0, 3.0))                                           # 13: isolated
    vertices.append((0.0, 4.0, 1.0))                                           # 14: on a degenerate face
    faces.append((14, 14, 0))                                                  # degenerate
    faces.append((0, 1, 5))                                                    # repeat of a strip face
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def _torus():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=8, minor_sections=6)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _holes_and_components():
    """An icosphere with three holes, plus a second, shifted icosphere."""
    vertices, faces = _icosphere()
    holed = np.delete(faces, [0, 1, 30, 55], axis=0)
    return (np.concatenate([vertices, vertices + 3.0]),
            np.concatenate([holed, faces + len(vertices)]))


def _build(chunks) -> bytes:
    """A container (spec section 2) around ``(type, flags, payload)`` chunks."""
    offset = 16 + 28 * len(chunks) + 4
    table = MAGIC + bytes([1, 0, 0, 0]) + struct.pack("<I", len(chunks))
    for name, flags, payload in chunks:
        table += name.encode("ascii") + struct.pack("<IQQI", flags, offset, len(payload), zlib.crc32(payload))
        offset += len(payload)
    table += struct.pack("<I", zlib.crc32(table))
    return table + b"".join(payload for _, _, payload in chunks)


ERROR_CLASS = {"not-a-stream": M.NotAStreamError, "unsupported": M.UnsupportedVersionError,
               "corrupt": M.CorruptStreamError, "limit": M.LimitExceededError}


def _outcome(data: bytes):
    """Both decoders' results: ``None`` when both refuse (with the same class of error,
    section 12), else the reference's."""
    ref_error = impl_error = None
    try:
        ref = ref_decode(data)
    except ReferenceDecodeError as exc:
        ref, ref_error = None, ERROR_CLASS[exc.kind]
    try:
        M.decode(data)
    except M.MeshseqError as exc:
        impl_error = type(exc)
    assert ref_error is impl_error, f"reference: {ref_error}, meshseq_format: {impl_error}"
    if ref is not None:
        _check(data)
    return ref


def _check(data: bytes) -> dict:
    ref = ref_decode(data)
    seq = M.decode(data)
    grid = np.stack([np.asarray(g, dtype=np.int64) for g in M.StreamDecoder(data).iter_grid_frames()])
    faces = np.asarray(ref["faces"], dtype=np.int64).reshape(-1, 3)
    assert np.array_equal(faces, np.asarray(seq.faces, dtype=np.int64).reshape(-1, 3))
    ref_grid = np.asarray(ref["grid_frames"], dtype=np.int64)
    assert ref_grid.shape == grid.shape
    assert np.array_equal(ref_grid, grid)
    ref_pos = np.asarray(ref["float_frames"], dtype=np.float32)
    assert ref_pos.dtype == seq.positions.dtype == np.float32
    assert np.array_equal(ref_pos.view(np.uint32), np.asarray(seq.positions).view(np.uint32))
    return ref


def _encode(positions, faces, **options) -> bytes:
    return M.encode(M.MeshSequence(positions=positions, faces=faces), M.EncodeOptions(**options))


def test_golden_stream():
    ref = _check(GOLDEN.read_bytes())
    assert len(ref["grid_frames"]) == ref["header"]["n_frames"]
    assert len(ref["segment_starts"]) > 1


CASES = {
    "default": {},
    "keyframe_interval": {"keyframe_interval": 2},
    "mode_none": {"error_prediction": "none"},
    "mode_temporal": {"error_prediction": "temporal"},
    "mode_spatial": {"error_prediction": "spatial"},
    "keep_face_order": {"keep_face_order": True},
    "bits6": {"bits": 6},
    "bits16": {"bits": 16},
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_icosphere(name):
    vertices, faces = _icosphere()
    ref = _check(_encode(_animate(vertices, n_frames=5), faces, **CASES[name]))
    assert len(ref["faces"]) == len(faces)


@pytest.mark.parametrize("options", [{}, {"keep_face_order": True}, {"bits": 6, "keyframe_interval": 3},
                                     {"bits": 16, "error_prediction": "spatial"}])
def test_irregular_mesh(options):
    vertices, faces = _odd_mesh()
    _check(_encode(_animate(vertices, n_frames=4, noise=0.01, seed=1), faces, **options))


@pytest.mark.parametrize("options", [{}, {"keep_face_order": True, "keyframe_interval": 2}])
def test_torus_split_and_merge(options):
    vertices, faces = _torus()
    _check(_encode(_animate(vertices, n_frames=4), faces, **options))


@pytest.mark.parametrize("options", [{}, {"keep_face_order": True}])
def test_holes_and_two_components(options):
    vertices, faces = _holes_and_components()
    _check(_encode(_animate(vertices, n_frames=3), faces, **options))


def test_triangle_soup():
    """Random triangles, degenerate ones and repeats included: mostly fallback faces."""
    rng = np.random.default_rng(3)
    faces = rng.integers(0, 30, size=(60, 3))
    faces[5] = (4, 4, 9)
    faces[6] = faces[7]
    vertices = rng.normal(size=(32, 3))
    for options in ({}, {"keep_face_order": True, "bits": 6}):
        _check(_encode(_animate(vertices, n_frames=3, seed=2), faces, **options))


def test_larger_sphere():
    trimesh = pytest.importorskip("trimesh")
    mesh = trimesh.creation.icosphere(subdivisions=3)
    _check(_encode(_animate(np.asarray(mesh.vertices), n_frames=4), np.asarray(mesh.faces),
                   keyframe_interval=3, error_prediction="spatial"))


def test_meta_submeshes():
    vertices, faces = _holes_and_components()
    subs = (M.SubMesh("a", 0, 42, 0, 76, mesh_name="m", primitive=1), M.SubMesh("b", 42, 42, 76, 80))
    seq = M.MeshSequence(positions=_animate(vertices, n_frames=2), faces=faces, name="two", submeshes=subs)
    ref = _check(M.encode(seq, M.EncodeOptions(keep_face_order=True)))
    assert ref["meta"]["name"] == "two"
    assert [s["name"] for s in ref["meta"]["submeshes"]] == ["a", "b"]


def test_static_and_single_frame():
    vertices, faces = _icosphere()
    _check(_encode(_animate(vertices, n_frames=1), faces))
    _check(_encode(np.repeat(vertices[None].astype(np.float32), 3, axis=0), faces))


def test_explicit_times_and_no_faces():
    vertices, faces = _icosphere()
    positions = _animate(vertices, n_frames=3)
    seq = M.MeshSequence(positions=positions, faces=faces, times=np.array([0.0, 0.5, 2.0]))
    ref = _check(M.encode(seq))
    assert ref["header"]["times"] == [0.0, 0.5, 2.0]
    _check(_encode(positions, np.zeros((0, 3), dtype=np.int64)))


def test_errors():
    data = GOLDEN.read_bytes()
    with pytest.raises(ReferenceDecodeError, match="magic"):
        ref_decode(b"not a stream at all")
    bad = bytearray(data)
    bad[8] = 2
    with pytest.raises(ReferenceDecodeError) as info:
        ref_decode(bytes(bad))
    assert info.value.kind == "unsupported"
    bad = bytearray(data)
    bad[-1] ^= 0xFF
    with pytest.raises(ReferenceDecodeError, match="CRC"):
        ref_decode(bytes(bad))
    for cut in (0, 1, 7, 8, 12, 20, 100, len(data) // 2, len(data) - 1):
        assert _outcome(data[:cut]) is None
    for junk in (b"\x89X", b"ab", b"\x89MSQ\r\n\x1a\x0b" + bytes(20)):
        assert _outcome(junk) is None


def test_container_variants_agree():
    """Chunk order, unknown chunks, truncated range-coded data and META variants:
    both decoders accept or refuse alike, and agree when they accept."""
    vertices, faces = _icosphere()
    chunks = parse_container(_encode(_animate(vertices, n_frames=3), faces))
    names = [c[0] for c in chunks]
    assert _outcome(_build(chunks)) is not None
    assert _outcome(_build([chunks[1], chunks[0]] + chunks[2:])) is not None
    assert _outcome(_build(chunks[:4] + [("XTRA", 0, b"abc")] + chunks[4:])) is not None
    assert _outcome(_build(chunks[:4] + [("XTRA", 1, b"abc")] + chunks[4:])) is None
    for name in ("CONN", "SEGM"):
        i = names.index(name)
        for cut in (1, 2, 5):
            cut_chunks = list(chunks)
            cut_chunks[i] = (name, chunks[i][1], chunks[i][2][:-cut])
            assert _outcome(_build(cut_chunks)) is None
    metas = {
        b'{"name": "x", "other": 1}': True,
        b'{}': True,
        b'{"submeshes": [{"name": "a", "vertex_start": 0, "vertex_count": 42, "face_start": 0, '
        b'"face_count": 80}]}': True,
        b'{"submeshes": [{"name": "a"}]}': False,
        b'{"submeshes": [{"name": "a", "vertex_start": 0, "vertex_count": 43, "face_start": 0, '
        b'"face_count": 1}]}': False,
        b'{"submeshes": [{"name": "a", "vertex_start": 0, "vertex_count": 1, "face_start": 0, '
        b'"face_count": 1, "colour": 2}]}': False,
        b'[1]': False,
        b'\xff': False,
    }
    for payload, valid in metas.items():
        assert (_outcome(_build(chunks[:4] + [("META", 0, payload)] + chunks[4:])) is not None) == valid, payload


def test_mutated_streams_agree():
    """Random byte changes inside chunk payloads (CRCs recomputed): both decoders
    refuse alike, and decode alike what they accept."""
    vertices, faces = _odd_mesh()
    chunks = parse_container(_encode(_animate(vertices, n_frames=3), faces, keyframe_interval=2,
                                     keep_face_order=True))
    rng = random.Random(7)
    accepted = refused = 0
    for _ in range(150):
        mutated = list(chunks)
        i = rng.randrange(len(mutated))
        name, flags, payload = mutated[i]
        payload = bytearray(payload)
        k = rng.randrange(len(payload))
        payload[k] = rng.randrange(256) if rng.random() < 0.5 else payload[k] ^ (1 << rng.randrange(8))
        mutated[i] = (name, flags, bytes(payload))
        if _outcome(_build(mutated)) is None:
            refused += 1
        else:
            accepted += 1
    assert accepted > 0 and refused > 0


@pytest.mark.xfail(reason="meshseq_format accepts a second META chunk; spec section 3 makes it corrupt",
                   strict=False)
def test_two_meta_chunks_are_corrupt():
    chunks = parse_container(GOLDEN.read_bytes())
    extra = [c for c in chunks if c[0] == "META"] or [("META", 0, b"{}")]
    data = _build(chunks[:1] + extra + chunks[1:])
    with pytest.raises(ReferenceDecodeError, match="more than one META"):
        ref_decode(data)
    assert _outcome(data) is None
