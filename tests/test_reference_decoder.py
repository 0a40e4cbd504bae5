"""The spec-literal reference decoder (conformance/reference) against meshseq_format.

The reference decoder is written from spec/meshseq.md alone and shares no code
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
from meshseq_conformance.reference import ReferenceDecodeError, decode as ref_decode
from meshseq_conformance.reference.container import MAGIC, parse_container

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


def test_connectivity_flags_agree():
    """Section 5.1: every value of the CONN flags byte; reserved bits and
    FACE_ORDER_DELTA without KEEP_FACE_ORDER are corrupt."""
    vertices, faces = _icosphere()
    chunks = parse_container(_encode(_animate(vertices, n_frames=2), faces, keep_face_order=True))
    i = [c[0] for c in chunks].index("CONN")
    accepted = []
    for flags in range(256):
        mutated = list(chunks)
        mutated[i] = ("CONN", 1, bytes([flags]) + chunks[i][2][1:])
        if _outcome(_build(mutated)) is not None:
            accepted.append(flags)
    assert chunks[i][2][0] in accepted and not [f for f in accepted if f & 0xF8 or f & 4 and not f & 1]


def test_mutated_streams_agree():
    """Random byte changes inside chunk payloads (CRCs recomputed): both decoders
    refuse alike, and decode alike what they accept."""
    vertices, faces = _odd_mesh()
    chunks = parse_container(_encode(_animate(vertices, n_frames=3), faces, keyframe_interval=2,
                                     keep_face_order=True))
    rng = random.Random(7)
    accepted = refused = 0
    non_empty = [k for k, chunk in enumerate(chunks) if chunk[2]]   # (RESC's payload is empty)
    for _ in range(150):
        mutated = list(chunks)
        i = rng.choice(non_empty)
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


def test_two_meta_chunks_are_corrupt():
    chunks = parse_container(GOLDEN.read_bytes())
    extra = [c for c in chunks if c[0] == "META"] or [("META", 0, b"{}")]
    data = _build(chunks[:1] + extra + chunks[1:])
    with pytest.raises(ReferenceDecodeError, match="more than one META"):
        ref_decode(data)
    assert _outcome(data) is None


class _RangeEncoder:
    """The LZMA range encoder matching the decoder of spec section 7 (test-only; its
    first output byte, always 0, is dropped because ``init()`` reads four bytes)."""

    def __init__(self) -> None:
        self.low, self.range, self.cache, self.cache_size, self.out = 0, 0xFFFFFFFF, 0, 1, bytearray()

    def _shift_low(self) -> None:
        if self.low < 0xFF000000 or self.low >= 1 << 32:
            carry = self.low >> 32
            temp = self.cache
            while self.cache_size:
                self.out.append((temp + carry) & 0xFF)
                temp = 0xFF
                self.cache_size -= 1
            self.cache = (self.low >> 24) & 0xFF
        self.cache_size += 1
        self.low = (self.low & 0x00FFFFFF) << 8

    def _normalise(self) -> None:
        while self.range < 1 << 24:
            self.range = (self.range << 8) & 0xFFFFFFFF
            self._shift_low()

    def bit(self, probs: list, i: int, b: int) -> None:
        p = probs[i]
        bound = (self.range >> 12) * p
        if b == 0:
            self.range = bound
            probs[i] = p + ((4096 - p) >> 5)
        else:
            self.low += bound
            self.range -= bound
            probs[i] = p - (p >> 5)
        self._normalise()

    def direct(self, value: int, n: int) -> None:
        for k in range(n - 1, -1, -1):
            self.range >>= 1
            if (value >> k) & 1:
                self.low += self.range
            self._normalise()

    def finish(self) -> bytes:
        for _ in range(5):
            self._shift_low()
        return bytes(self.out[1:])


def _one_vertex_stream(component, step: float = 1.0, origin=(0.0, 0.0, 0.0)) -> bytes:
    """A crafted stream: one vertex, no faces, one frame; ``component(enc, probs, axis)``
    codes the key frame's residual of each axis (spec sections 3, 5, 8)."""
    head = bytes([1, 0, 1, 10]) + struct.pack("<4d", *origin, step) + bytes([0]) + struct.pack("<d", 30.0) + b"\0"
    conn = _RangeEncoder()
    conn.bit([2048], 0, 0)                                  # COMPONENT: no component follows
    probs = [2048] * 2699
    seg = _RangeEncoder()
    for axis in range(3):
        component(seg, probs, axis)
    return _build([("HEAD", 1, head), ("CONN", 1, b"\0" + conn.finish()), ("PRED", 1, bytes([12, 0])),
                   ("FIDX", 1, bytes([1, 0])), ("SEGM", 1, bytes([0, 1]) + seg.finish())])


def _code_residual(value: int, n_override: int | None = None):
    """Code ``value`` on axis 0 (zeros on the others) for a vertex without neighbours:
    m = 45, sv = pv = sp = lean = pc = 0 (spec 8.2, 8.3)."""
    def component(enc, probs, axis):
        v = value if axis == 0 else 0
        m = 9 * 5 + 0
        if v == 0:
            enc.bit(probs, 0 + m, 0)
            return
        enc.bit(probs, 0 + m, 1)
        enc.bit(probs, 50 + ((0 + 3) * 5 + 0 + 2) * 3 + 0 + 1, int(v < 0))
        mag = abs(v)
        n = n_override or mag.bit_length()
        agree = (1 - 2 * int(v < 0)) * 0 + 1
        for i in range(1, n):
            enc.bit(probs, 155 + (m * 3 + agree) * 16 + min(i - 1, 15), 1)
        enc.bit(probs, 155 + (m * 3 + agree) * 16 + min(n - 1, 15), 0)
        if n >= 2:
            base = 2555 + (0 * 16 + min(n - 2, 15)) * 3
            b1 = (mag >> (n - 2)) & 1
            enc.bit(probs, base, b1)
            if n >= 3:
                enc.bit(probs, base + 1 + b1, (mag >> (n - 3)) & 1)
                enc.direct(mag & ((1 << (n - 3)) - 1), n - 3)
    return component


def test_crafted_grid_limits():
    """Hand-coded streams at the edges of section 4 and 8.3: |q| = 2^30 decodes, 2^30 + 1
    and a residual above 2^47 are corrupt, in both decoders."""
    for value in (0, 1, -1, 5, 1000, (1 << 30), -(1 << 30)):
        ref = _outcome(_one_vertex_stream(_code_residual(value)))
        assert ref is not None and ref["grid_frames"] == [[(value, 0, 0)]]
    for value in ((1 << 30) + 1, -(1 << 30) - 1, 1 << 47, (1 << 47) + 1, (1 << 48) - 1):
        assert _outcome(_one_vertex_stream(_code_residual(value))) is None
    # A unary prefix of 48 ones (bit length 49) is corrupt before any mantissa bit.
    with pytest.raises(ReferenceDecodeError, match="bit length above 48"):
        ref_decode(_one_vertex_stream(_code_residual(1 << 48)))
    assert _outcome(_one_vertex_stream(_code_residual(1 << 48))) is None
    with pytest.raises(ReferenceDecodeError, match="magnitude above 2"):
        ref_decode(_one_vertex_stream(_code_residual((1 << 48) - 1)))


def test_crafted_step_limit():
    """HEAD: max|origin| + 2^30 * step <= FLT_MAX (section 3.1)."""
    flt_max = 3.4028234663852886e38
    ok = flt_max / 2 ** 30
    assert _outcome(_one_vertex_stream(_code_residual(3), step=ok)) is not None
    assert _outcome(_one_vertex_stream(_code_residual(3), step=ok * 1.0000001)) is None
