"""Connectivity coding: round trips, hand-worked payloads and traversal facts.

Truth comes from outside the codec: faces are compared through a canonical set written
here from the spec's definition, small payloads are rebuilt symbol by symbol from the
spec text, and traversal facts (one dummy per boundary loop, MERGE count = genus, one
start per component) follow from topology.  What a payload holds (its traversal's
operations, its fallback faces) is read with the spec-literal reference decoder
(``meshseq_conformance.reference``, which shares no code with the library); the library
is used through ``encode_connectivity`` / ``decode_connectivity`` only.
"""

from __future__ import annotations

import tarfile
import time

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshseq_conformance.reference import connectivity as reference
from meshseq_conformance.reference.rangecoder import RangeDecoder
from meshseq_format import connectivity, connectivity_encoder
from meshseq_format.connectivity import Connectivity, decode_connectivity
from meshseq_format.connectivity_encoder import encode_connectivity
from meshseq_format.errors import CorruptStreamError, LimitExceededError, StreamError
from meshseq_format.rangecoder import BitEncoder, new_probs

from .helpers import canonical_faces

TETRA = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]


# --------------------------------------------------------------------------- helpers

def round_trip(faces, n_vertices: int, keep: bool = False) -> tuple[bytes, Connectivity]:
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    payload, expected = encode_connectivity(faces, n_vertices, keep)
    got = decode_connectivity(payload, n_vertices, len(faces))
    assert np.array_equal(got.order, expected.order)
    assert np.array_equal(got.faces, expected.faces)
    assert got.order.dtype == np.int64 and got.faces.dtype == np.int64
    assert got.faces.shape == (len(faces), 3)
    assert sorted(got.order.tolist()) == list(range(n_vertices))
    if keep:
        assert np.array_equal(got.faces, faces)
    else:
        assert [tuple(f) for f in got.faces.tolist()] == canonical_faces(faces)
    return payload, got


def grid(n: int, m: int, holes=()) -> tuple[np.ndarray, int]:
    """An n x m grid of quads (two triangles each), counter-clockwise, minus ``holes`` cells."""
    idx = np.arange((n + 1) * (m + 1)).reshape(n + 1, m + 1)
    faces = []
    for i in range(n):
        for j in range(m):
            if (i, j) not in holes:
                a, b, c, d = idx[i, j], idx[i, j + 1], idx[i + 1, j + 1], idx[i + 1, j]
                faces += [(a, b, c), (a, c, d)]
    return np.array(faces, dtype=np.int64), (n + 1) * (m + 1)


def voxel_surface(filled: np.ndarray) -> tuple[np.ndarray, int]:
    """The closed, outward-oriented triangle surface of a set of unit voxels."""
    pad = np.pad(np.asarray(filled, dtype=bool), 1)
    index: dict[tuple[int, int, int], int] = {}
    faces = []
    for cell in zip(*np.nonzero(pad)):
        for axis in range(3):
            for sign in (1, -1):
                nb = list(cell)
                nb[axis] += sign
                if pad[tuple(nb)]:
                    continue
                u, v = [a for a in range(3) if a != axis]
                base = list(cell)
                base[axis] += sign > 0
                corners = []
                for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                    c = list(base)
                    c[u] += du
                    c[v] += dv
                    corners.append(tuple(int(x) for x in c))
                p = np.array(corners, dtype=float)
                if np.cross(p[1] - p[0], p[2] - p[0])[axis] * sign < 0:
                    corners.reverse()
                q = [index.setdefault(c, len(index)) for c in corners]
                faces += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
    return np.array(faces, dtype=np.int64), len(index)


def genus_plate(genus: int) -> tuple[np.ndarray, int]:
    """A closed surface of the given genus: a bar of voxels with ``genus`` through-holes."""
    vox = np.ones((2 * genus + 1, 3, 1), dtype=bool)
    for h in range(genus):
        vox[2 * h + 1, 1, 0] = False
    return voxel_surface(vox)


def earlier_neighbour_misses(faces: np.ndarray, order: np.ndarray) -> int:
    """Vertices (of faces) with no neighbour of lower rank in ``order``."""
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    r = rank[faces]
    lowest_other = np.full(len(order), np.iinfo(np.int64).max)
    for j in range(3):
        others = np.minimum(r[:, (j + 1) % 3], r[:, (j + 2) % 3])
        np.minimum.at(lowest_other, r[:, j], others)
    used = np.unique(r)
    return int(np.count_nonzero(lowest_other[used] > used))


class TracingTraversal(reference.Traversal):
    """The reference decoder's traversal (spec section 5.4), noting its operations:
    ("start", valences), ("add", valence), ("dummy", valence), ("split",), ("merge",)."""

    def __init__(self, payload: bytes, n_vertices: int, n_faces: int) -> None:
        super().__init__(RangeDecoder(payload[1:]), reference.Tables(), n_vertices, n_faces)
        self.events: list[tuple] = []
        self.valences: list[int] = []    # read since the last operation

    def VALENCE(self) -> int:
        valence = super().VALENCE()
        self.valences.append(valence)
        if len(self.valences) == 3:      # only a component's first face reads three in a row
            self.events.append(("start", tuple(self.valences)))
            self.valences = []
        return valence

    def INSERT(self, x: int, valence: int) -> None:
        self.events.append(("add" if x >= 0 else "dummy", valence))
        self.valences = []
        super().INSERT(x, valence)

    def SPLIT(self, offset: int, free_a: int) -> None:
        self.events.append(("split",))
        super().SPLIT(offset, free_a)

    def MERGE(self, depth: int, offset: int, free_a: int) -> None:
        self.events.append(("merge",))
        super().MERGE(depth, offset, free_a)


@pytest.fixture
def trace():
    """Decodes a payload (the library must accept it) and returns the traversal's operations."""

    def decode_events(payload: bytes, n_vertices: int, n_faces: int) -> list[tuple]:
        decode_connectivity(payload, n_vertices, n_faces)
        traversal = TracingTraversal(payload, n_vertices, n_faces)
        traversal.run()
        return traversal.events

    return decode_events


def fallback_faces(faces, n_vertices: int, keep: bool = False) -> list[tuple[int, int, int]]:
    """The faces that ``encode_connectivity`` sends to the fallback list (spec section 5.6),
    canonically rotated, in input indices: read from its payload by the reference decoder."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    payload = encode_connectivity(faces, n_vertices, keep)[0]
    traversal = reference.Traversal(RangeDecoder(payload[1:]), reference.Tables(), n_vertices, len(faces))
    traversal.run()
    proper = [f for f in traversal.faces if min(f) >= 0]
    order = reference.read_permutation(traversal, bool(payload[0] & reference.PERMUTATION_DELTA))
    ranks = reference.read_fallback(traversal, len(faces) - len(proper))
    return reference.canonical_faces([(order[a], order[b], order[c]) for a, b, c in ranks])


def count(events: list[tuple], kind: str) -> int:
    return sum(e[0] == kind for e in events)


class SpecWriter:
    """The symbol codes of the spec's section 2, written from the spec text."""

    def __init__(self) -> None:
        self.enc = BitEncoder()
        self.component, self.op, self.valence_probs = new_probs(1), new_probs(6), new_probs(48)
        self.dummy = new_probs(32)
        self.valence_context = 1

    def eg(self, table: np.ndarray, value: int) -> None:
        n = (value + 1).bit_length() - 1
        for i in range(n):
            self.enc.bit(table, min(i, 31), 1)
        self.enc.bit(table, min(n, 31), 0)
        self.enc.direct(value + 1 - (1 << n), n)

    def valence(self, valence: int) -> None:
        assert 2 <= valence < 17
        node = 1
        for i in (3, 2, 1, 0):
            bit = ((valence - 2) >> i) & 1
            self.enc.bit(self.valence_probs, 16 * self.valence_context + node, bit)
            node = 2 * node + bit
        self.valence_context = 0 if valence < 6 else (1 if valence == 6 else 2)

    def add(self, ctx: int, valence: int) -> None:
        self.enc.bit(self.op, 3 * ctx, 0)
        self.valence(valence)

    def dummy_add(self, ctx: int, valence: int) -> None:
        self.enc.bit(self.op, 3 * ctx, 1)
        self.enc.bit(self.op, 3 * ctx + 1, 0)
        self.eg(self.dummy, valence - 3)

    def payload(self, flags: int) -> bytes:
        return bytes([flags]) + self.enc.finish()


# --------------------------------------------------------------------------- hand-worked payloads

def test_single_triangle_payload_by_hand():
    # Start triangle (0,1,2), valences 3 (each vertex also meets the boundary's dummy).
    # The focus has one free edge (ctx 0): DUMMY of valence 3 closes everything.
    # Permutation: deltas 0,1,2 cost 9 bits as exp-Golomb, more than 3 x 2 fixed bits.
    w = SpecWriter()
    w.enc.bit(w.component, 0, 1)
    for _ in range(3):
        w.valence(3)
    w.dummy_add(0, 3)
    w.enc.bit(w.component, 0, 0)
    for v in (0, 1, 2):
        w.enc.direct(v, 2)
    payload, got = round_trip([[2, 0, 1]], 3)
    assert payload == w.payload(0)
    assert got.order.tolist() == [0, 1, 2]
    assert got.faces.tolist() == [[0, 1, 2]]


def test_tetrahedron_payload_by_hand(trace):
    # Closed, all valences 3: start (0,1,2); the face across 2->0 brings vertex 3 (ADD 3)
    # and then every slot is full.  Permutation deltas 0,1,2,1 (reference of 3 is 2).
    w = SpecWriter()
    w.enc.bit(w.component, 0, 1)
    for _ in range(3):
        w.valence(3)
    w.add(0, 3)
    w.enc.bit(w.component, 0, 0)
    for v in range(4):
        w.enc.direct(v, 2)
    payload, got = round_trip(TETRA, 4)
    assert payload == w.payload(0)
    assert got.order.tolist() == [0, 1, 2, 3]
    assert trace(payload, 4, 4) == [("start", (3, 3, 3)), ("add", 3)]


# --------------------------------------------------------------------------- traversal facts

def test_grid_with_boundary_has_one_dummy(trace):
    faces, n = grid(3, 3)
    payload, got = round_trip(faces, n)
    events = trace(payload, n, len(faces))
    assert [e for e in events if e[0] == "dummy"] == [("dummy", 12)]
    assert count(events, "merge") == 0
    assert count(events, "start") == 1
    assert earlier_neighbour_misses(faces, got.order) == 1


def test_mesh_with_hole_has_a_dummy_per_loop(trace):
    faces, n = grid(4, 4, holes={(1, 1)})
    payload, _ = round_trip(faces, n)
    events = trace(payload, n, len(faces))
    assert sorted(e[1] for e in events if e[0] == "dummy") == [4, 16]
    assert count(events, "merge") == 0


def test_two_components(trace):
    faces = np.concatenate([np.array(TETRA) + 3, [[0, 1, 2]]])
    payload, got = round_trip(faces, 7)
    events = trace(payload, 7, 5)
    assert count(events, "start") == 2
    assert got.order[:3].tolist() == [0, 1, 2]      # the component of the first canonical face
    assert earlier_neighbour_misses(faces, got.order) == 2


@pytest.mark.parametrize("genus", [0, 1, 2, 3])
def test_merges_equal_genus(trace, genus):
    # Euler: a closed surface of genus g needs exactly g MERGE operations; g > 0 also SPLITs.
    faces, n = genus_plate(genus)
    assert n - len(faces) // 2 == 2 - 2 * genus
    payload, got = round_trip(faces, n)
    events = trace(payload, n, len(faces))
    assert count(events, "merge") == genus
    assert count(events, "split") >= genus
    assert count(events, "dummy") == 0
    assert earlier_neighbour_misses(faces, got.order) == 1


def test_torus_needs_split_and_merge(trace):
    t = trimesh.creation.torus(1.0, 0.4, major_sections=8, minor_sections=5)
    payload, got = round_trip(t.faces, len(t.vertices))
    events = trace(payload, len(t.vertices), len(t.faces))
    assert count(events, "merge") == 1 and count(events, "split") >= 1
    assert earlier_neighbour_misses(np.asarray(t.faces), got.order) == 1


def test_dihedron_is_valence_coded(trace):
    # Two triangles on the same three vertices, opposite orientation: a closed sphere
    # whose vertices all have valence 2.
    payload, _ = round_trip([[0, 1, 2], [0, 2, 1]], 3)
    assert trace(payload, 3, 2) == [("start", (2, 2, 2))]


# --------------------------------------------------------------------------- fallback

def test_non_manifold_edge(trace):
    faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]]
    payload, got = round_trip(faces, 5)
    assert trace(payload, 5, 3) == []                 # all three faces on edge 0-1 fall back
    assert got.order.tolist() == [0, 1, 2, 3, 4]


def test_fin_on_a_sphere():
    s = trimesh.creation.icosphere(1)
    faces = np.asarray(s.faces, dtype=np.int64)
    a, b = faces[0, :2]
    faces = np.concatenate([faces, [[a, b, len(s.vertices)]]])
    dropped = fallback_faces(faces, len(s.vertices) + 1)
    assert len(dropped) == 3 and all({int(a), int(b)} <= set(f) for f in dropped)
    round_trip(faces, len(s.vertices) + 1)


def test_bow_tie_keeps_the_larger_fan(trace):
    faces = [[0, 1, 2], [0, 2, 3], [0, 4, 5]]        # vertex 0: a 2-face fan and a 1-face fan
    assert fallback_faces(faces, 6) == [(0, 4, 5)]
    payload, got = round_trip(faces, 6)
    assert count(trace(payload, 6, 3), "start") == 1
    assert got.order.tolist() == [0, 1, 2, 3, 4, 5]


def test_inconsistent_orientation():
    faces = [[0, 1, 2], [0, 1, 3], [2, 1, 4]]        # edge 0->1 used twice in the same direction
    assert fallback_faces(faces, 5) == [(0, 1, 3)]
    round_trip(faces, 5)
    round_trip(faces, 5, keep=True)


def test_degenerate_and_duplicate_faces():
    faces = [[0, 1, 2], [1, 2, 0], [0, 1, 2], [0, 0, 1], [3, 3, 3], [2, 1, 1], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    assert len(fallback_faces(faces, 4)) == 5        # all but one copy of the tetrahedron's faces
    for k in (False, True):
        round_trip(faces, 4, keep=k)


def test_isolated_vertices():
    _, got = round_trip([[5, 6, 7]], 10)
    assert got.order.tolist() == [5, 6, 7, 0, 1, 2, 3, 4, 8, 9]


@pytest.mark.parametrize("n_vertices", [0, 1, 5])
def test_empty_face_list(n_vertices):
    for k in (False, True):
        _, got = round_trip(np.zeros((0, 3), dtype=np.int64), n_vertices, keep=k)
        assert got.order.tolist() == list(range(n_vertices))


def test_keep_face_order_gives_the_input():
    rng = np.random.default_rng(5)
    s = trimesh.creation.icosphere(2)
    faces = np.asarray(s.faces, dtype=np.int64)[rng.permutation(len(s.faces))]
    faces = np.array([np.roll(f, int(r)) for f, r in zip(faces, rng.integers(0, 3, len(faces)))])
    faces = np.concatenate([faces, [[7, 7, 3], [faces[0, 1], faces[0, 2], faces[0, 0]]]])
    payload, _ = round_trip(faces, len(s.vertices), keep=True)
    assert payload[0] & connectivity.FLAG_KEEP_FACE_ORDER
    plain, _ = round_trip(faces, len(s.vertices), keep=False)
    assert not plain[0] & connectivity.FLAG_KEEP_FACE_ORDER and len(plain) < len(payload)


def test_reencoding_the_decoded_faces_is_idempotent():
    t = trimesh.creation.torus(1.0, 0.4, major_sections=8, minor_sections=5)
    faces = np.asarray(t.faces)[::-1]
    payload, got = round_trip(faces, len(t.vertices))
    again, _ = encode_connectivity(got.faces, len(t.vertices), False)
    assert again == payload


@st.composite
def damaged_meshes(draw):
    kind = draw(st.sampled_from(["icosphere", "torus", "box"]))
    if kind == "icosphere":
        mesh = trimesh.creation.icosphere(draw(st.integers(0, 2)))
    elif kind == "torus":
        mesh = trimesh.creation.torus(1.0, 0.4, major_sections=draw(st.integers(3, 9)),
                                      minor_sections=draw(st.integers(3, 6)))
    else:
        mesh = trimesh.creation.box()
    faces = np.asarray(mesh.faces, dtype=np.int64)
    n = len(mesh.vertices)
    keep = draw(st.lists(st.booleans(), min_size=len(faces), max_size=len(faces)))
    faces = faces[np.array(keep, dtype=bool)]
    relabel = np.array(draw(st.permutations(range(n))), dtype=np.int64)
    return relabel[faces], n, draw(st.booleans())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(damaged_meshes())
def test_random_damaged_primitives(case):
    faces, n, keep = case
    round_trip(faces, n, keep)


# --------------------------------------------------------------------------- robustness

def test_unknown_flags_are_corrupt():
    payload, _ = encode_connectivity(TETRA, 4, False)
    for flags in (0x08, 0x80, connectivity.FLAG_FACE_ORDER_DELTA):
        with pytest.raises(CorruptStreamError):
            decode_connectivity(bytes([flags]) + payload[1:], 4, 4)
    with pytest.raises(CorruptStreamError):
        decode_connectivity(b"", 4, 4)


def test_damaged_payloads_raise_stream_errors():
    rng = np.random.default_rng(11)
    cases = []
    for faces, n in (genus_plate(1), grid(3, 4, holes={(1, 1)})):
        for k in (False, True):
            cases.append((encode_connectivity(faces, n, k)[0], n, len(faces)))
    for i in range(1500):
        payload, n, f = cases[i % len(cases)]
        data = bytearray(payload)
        mode = i % 3
        if mode == 0:
            data[rng.integers(len(data))] ^= 1 << int(rng.integers(8))
        elif mode == 1:
            data = data[:rng.integers(len(data))]
        else:
            data = bytearray(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8))
        try:
            got = decode_connectivity(bytes(data), n, f)
        except StreamError as e:
            assert isinstance(e, (CorruptStreamError, LimitExceededError))
            continue
        assert got.faces.shape == (f, 3) and sorted(got.order.tolist()) == list(range(n))


def test_the_spec_text_reads_the_encoders_payloads_as_the_library_does():
    for faces, n in (genus_plate(2), grid(4, 4, holes={(1, 1)}), (np.array(TETRA), 4)):
        for keep in (False, True):
            payload, expected = encode_connectivity(faces, n, keep)
            ref_faces, ref_order = reference.decode_connectivity(payload, n, len(faces))
            assert ref_order == expected.order.tolist() and ref_faces == [tuple(f) for f in expected.faces.tolist()]


def test_decoder_grows_its_traversal_room(monkeypatch):
    # With room for one iteration at first, the decoder retries with doubled room.
    monkeypatch.setattr(connectivity, "_initial_capacity", lambda v, f, b: 1)
    faces, n = genus_plate(3)
    for keep in (False, True):
        payload, expected = encode_connectivity(faces, n, keep)
        got = decode_connectivity(payload, n, len(faces))
        assert np.array_equal(got.order, expected.order) and np.array_equal(got.faces, expected.faces)


def test_claimed_face_count_beyond_the_data_fails_cleanly():
    # The decoder's memory follows the data, not the face count the caller claims.
    payload, _ = encode_connectivity(TETRA, 4, False)
    for n_vertices in (4, 5):
        with pytest.raises(CorruptStreamError):
            decode_connectivity(payload, n_vertices, 10 ** 12)


def test_walk_budget(monkeypatch):
    faces, n = genus_plate(2)
    payload, _ = round_trip(faces, n)
    monkeypatch.setattr(connectivity, "_walk_budget", lambda v, f: 0)
    monkeypatch.setattr(connectivity_encoder, "_walk_budget", lambda v, f: 0)
    with pytest.raises(LimitExceededError):
        decode_connectivity(payload, n, len(faces))
    # The encoder, held to the same budget, sends the component through the fallback.
    fallback, got = round_trip(faces, n)
    assert len(fallback) > len(payload)
    assert got.order.tolist() == list(range(n))


# --------------------------------------------------------------------------- real data

def read_first_obj_faces(path) -> tuple[np.ndarray, int]:
    with tarfile.open(path, "r|xz") as tar:
        for member in tar:
            if member.isfile() and member.name.endswith(".obj"):
                lines = tar.extractfile(member).read().decode().splitlines()
                break
    n = sum(line.startswith("v ") for line in lines)
    faces = [[int(tok.split("/")[0]) - 1 for tok in line.split()[1:4]] for line in lines if line.startswith("f ")]
    return np.array(faces, dtype=np.int64), n


def test_samba(shared):
    faces, n = read_first_obj_faces(shared("seq/samba/samba.obj.tar.xz"))
    assert (n, len(faces)) == (9971, 19938)
    t0 = time.perf_counter()
    payload, expected = encode_connectivity(faces, n, False)
    t1 = time.perf_counter()
    got = decode_connectivity(payload, n, len(faces))
    t2 = time.perf_counter()
    assert np.array_equal(got.order, expected.order) and np.array_equal(got.faces, expected.faces)
    assert [tuple(f) for f in got.faces.tolist()] == canonical_faces(faces)
    assert earlier_neighbour_misses(faces, got.order) == 1
    traversal = reference.Traversal(RangeDecoder(payload[1:]), reference.Tables(), n, len(faces))
    traversal.run()
    traversal_bits = 8 * (1 + traversal.rc.pos - 4)
    print(f"\nsamba connectivity: {8 * len(payload) / n:.2f} bits/vertex in all, "
          f"~{traversal_bits / n:.2f} without the permutation; encode {t1 - t0:.2f} s, decode {t2 - t1:.2f} s")
    assert 8 * len(payload) / n < 12
