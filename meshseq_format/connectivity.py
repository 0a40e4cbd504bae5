"""Connectivity coding (spec section "Connectivity"): Touma–Gotsman valence coding of
the manifold, consistently oriented part of the mesh, plus a plain fallback for the rest.

The traversal grows a decoded region from a start triangle.  Its boundary is a stack of
cyclic *active lists* of vertex slots, each slot knowing how many of its vertex's edges
are still undecoded ("free").  The focus (head of the current list) conquers the face
across the edge from its predecessor: a new vertex with its valence (ADD, or DUMMY for
the dummy vertex that closes a boundary loop), or a vertex already on a list (SPLIT
of the current list, MERGE with a stacked one).  A slot whose free count reaches zero
closes its last face.  Because one state machine, ``_Traversal``, is driven by the
encoder (from the mesh) and by the decoder (from the stream), both stay in step.

Faces that valence coding cannot carry (degenerate, duplicate, on non-manifold or
inconsistently oriented edges, extra fans at non-manifold vertices) go to the fallback
list as fixed-width vertex ranks.  Vertices the traversal never reaches are appended
to the coding order in increasing original index.  The original vertex numbering and,
on request, the exact input face order are sent after the traversal.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .errors import CorruptStreamError, InvalidSequenceError, LimitExceededError
from .rangecoder import BitDecoder, BitEncoder, new_probs

FLAG_KEEP_FACE_ORDER = 0x01
FLAG_PERMUTATION_DELTA = 0x02
FLAG_FACE_ORDER_DELTA = 0x04
_KNOWN_FLAGS = FLAG_KEEP_FACE_ORDER | FLAG_PERMUTATION_DELTA | FLAG_FACE_ORDER_DELTA

OP_ADD, OP_DUMMY, OP_SPLIT, OP_MERGE = 0, 1, 2, 3

VALENCE_CONTEXTS = 3      # context of a valence: the valence of the previous ADD (<6, 6, >6)
VALENCE_TREE_BITS = 4     # valence-2 in 0..14 by a bit tree, 15 escapes to an exp-Golomb tail
VALENCE_ESCAPE = (1 << VALENCE_TREE_BITS) - 1
OP_CONTEXTS = 2           # context of the op type: focus has one free edge left, or more
EG_CONTEXTS = 32          # unary-prefix probabilities of one exp-Golomb table
EG_MAX_PREFIX = 40        # longer prefixes are corrupt


def _walk_budget(n_vertices: int, n_faces: int) -> int:
    """Most list steps SPLIT/MERGE may make the decoder walk in one payload."""
    return 8 * (n_vertices + n_faces) + 65536


@dataclass(frozen=True, eq=False)
class Connectivity:
    """Decoded connectivity.

    order: (V,) int64; ``order[rank]`` is the original index of the vertex the decoder
        learns at position ``rank``; the geometry stages code vertices in this order.
    faces: (F, 3) int64 original vertex indices, exactly as the decoder outputs them.
    """

    order: np.ndarray
    faces: np.ndarray


# --------------------------------------------------------------------------- canonical faces

def _canonical_rotation(faces: np.ndarray) -> np.ndarray:
    """Each face rotated to its lexicographically smallest cyclic rotation (orientation kept)."""
    best = faces.copy()
    for k in (1, 2):
        cand = np.roll(faces, -k, axis=1)
        better = (cand[:, 0] < best[:, 0]) | ((cand[:, 0] == best[:, 0]) & (
            (cand[:, 1] < best[:, 1]) | ((cand[:, 1] == best[:, 1]) & (cand[:, 2] < best[:, 2]))))
        best[better] = cand[better]
    return best


def _canonical_faces(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The canonical face list (rotated, then sorted) and each input face's position in it."""
    rotated = _canonical_rotation(faces)
    sort = np.lexsort((rotated[:, 2], rotated[:, 1], rotated[:, 0]))
    position = np.empty(len(faces), dtype=np.int64)
    position[sort] = np.arange(len(faces), dtype=np.int64)
    return rotated[sort], position


def _face_rotations(faces: np.ndarray, canonical: np.ndarray) -> np.ndarray:
    """Smallest k with ``faces[i] == roll(canonical[i], -k)``."""
    rot = np.full(len(faces), 2, dtype=np.int64)
    for k in (1, 0):
        rot[np.all(np.roll(canonical, -k, axis=1) == faces, axis=1)] = k
    return rot


# --------------------------------------------------------------------------- fast-path selection

def _fast_path(canonical: np.ndarray, n_vertices: int) -> np.ndarray:
    """Mask of the canonical faces valence coding can carry (encoder's choice, not normative).

    Removed, in this order: degenerate faces; repeats of a face; every face on an edge with
    more than two faces; the later face of a pair that runs an edge the same way; then, per
    vertex with several fans, all but its largest fan, repeated until every vertex has one.
    """
    n = len(canonical)
    keep = ~((canonical[:, 0] == canonical[:, 1]) | (canonical[:, 1] == canonical[:, 2])
             | (canonical[:, 0] == canonical[:, 2]))
    if n > 1:
        keep[1:] &= ~np.all(canonical[1:] == canonical[:-1], axis=1)
    ids = np.flatnonzero(keep)
    tail, head = canonical[ids], np.roll(canonical[ids], -1, axis=1)
    lo, hi = np.minimum(tail, head).ravel(), np.maximum(tail, head).ravel()
    _, inverse, counts = np.unique(lo * n_vertices + hi, return_inverse=True, return_counts=True)
    over = counts[inverse].reshape(-1, 3) > 2
    keep[ids[over.any(axis=1)]] = False
    ids = np.flatnonzero(keep)
    directed = (canonical[ids] * n_vertices + np.roll(canonical[ids], -1, axis=1)).ravel()
    order = np.argsort(directed, kind="stable")
    repeat = np.zeros(len(directed), dtype=bool)
    repeat[order[1:]] = directed[order[1:]] == directed[order[:-1]]
    keep[ids[repeat.reshape(-1, 3).any(axis=1)]] = False
    while True:
        removed = _extra_fans(canonical, keep, n_vertices)
        if not len(removed):
            return keep
        keep[removed] = False


def _extra_fans(canonical: np.ndarray, keep: np.ndarray, n_vertices: int) -> np.ndarray:
    """Kept faces that lie in a fan other than the largest one of one of their vertices."""
    ids = np.flatnonzero(keep)
    if not len(ids):
        return ids
    f = canonical[ids]
    k = len(ids)
    corner = np.arange(3 * k).reshape(k, 3)
    tail, head = f, np.roll(f, -1, axis=1)
    key = (tail * n_vertices + head).ravel()
    twin_key = (head * n_vertices + tail).ravel()
    sort = np.argsort(key)
    where = np.searchsorted(key[sort], twin_key)
    where = np.minimum(where, len(key) - 1)
    found = key[sort][where] == twin_key
    he = np.flatnonzero(found)
    twin = sort[where[found]]
    # Half-edge 3*face+j runs from corner j to corner j+1 of its face.  It and its twin have
    # the same two end vertices: link the two corners at the tail, and the two at the head.
    face_h, j_h = he // 3, he % 3
    face_t, j_t = twin // 3, twin % 3
    a = np.concatenate([corner[face_h, j_h], corner[face_h, (j_h + 1) % 3]])
    b = np.concatenate([corner[face_t, (j_t + 1) % 3], corner[face_t, j_t]])
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(3 * k, 3 * k))
    _, label = connected_components(graph, directed=False)
    size = np.bincount(label)
    vertex = f.ravel()
    rank = np.lexsort((label, -size[label], vertex))
    first = np.ones(3 * k, dtype=bool)
    first[1:] = vertex[rank[1:]] != vertex[rank[:-1]]
    best = np.empty(n_vertices, dtype=np.int64)
    best[vertex[rank[first]]] = label[rank[first]]
    extra = label != best[vertex]
    return ids[np.unique(np.flatnonzero(extra) // 3)]


def _close_boundaries(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, int]:
    """Append one dummy vertex (numbered from ``n_vertices``) per boundary loop with its fan."""
    if not len(faces):
        return faces.reshape(0, 3), 0
    tail, head = faces.ravel(), np.roll(faces, -1, axis=1).ravel()
    key = tail * n_vertices + head
    boundary = ~np.isin(head * n_vertices + tail, key)
    bt, bh = tail[boundary], head[boundary]
    if not len(bt):
        return faces, 0
    graph = coo_matrix((np.ones(len(bt), dtype=np.int8), (bt, bh)), shape=(n_vertices, n_vertices))
    _, label = connected_components(graph, directed=False)
    loops, dense = np.unique(label[bt], return_inverse=True)
    dummy = n_vertices + dense
    return np.concatenate([faces, np.stack([bh, bt, dummy], axis=1)]), len(loops)


# --------------------------------------------------------------------------- traversal state

class _Traversal:
    """The decoder's traversal state (normative behaviour), shared with the encoder.

    Slots live in parallel lists; ``head``/``length`` describe the current active list,
    ``stack`` holds ``[head, length]`` of the others.  Every method raises
    CorruptStreamError on an impossible request, so hostile streams stop cleanly.
    """

    def __init__(self, budget: int) -> None:
        self.vert: list[int] = []
        self.prv: list[int] = []
        self.nxt: list[int] = []
        self.free: list[int] = []
        self.alive: list[bool] = []
        self.faces: list[tuple[int, int, int]] = []
        self.stack: list[list[int]] = []
        self.head = -1
        self.length = 0
        self.walked = 0
        self.budget = budget

    def _slot(self, vertex: int, free: int) -> int:
        s = len(self.vert)
        self.vert.append(vertex)
        self.prv.append(s)
        self.nxt.append(s)
        self.free.append(free)
        self.alive.append(True)
        return s

    def _face(self, a: int, b: int, c: int) -> None:
        va, vb, vc = self.vert[a], self.vert[b], self.vert[c]
        if va == vb or vb == vc or va == vc:
            raise CorruptStreamError("connectivity traversal produced a degenerate face")
        self.faces.append((va, vb, vc))

    def start(self, vertices: tuple[int, int, int], valences: tuple[int, int, int]) -> None:
        """Decode the start triangle of a new component."""
        s = [self._slot(v, d - 2) for v, d in zip(vertices, valences)]
        for i in range(3):
            self.nxt[s[i]] = s[(i + 1) % 3]
            self.prv[s[(i + 1) % 3]] = s[i]
        self.faces.append(tuple(vertices))
        self.head, self.length = s[0], 3
        self._close(s)

    def add(self, vertex: int, valence: int) -> None:
        """ADD/DUMMY: the face (focus, predecessor, new vertex)."""
        f = self.head
        p = self.prv[f]
        x = self._slot(vertex, valence - 2)
        self.prv[x], self.nxt[x] = p, f
        self.nxt[p] = x
        self.prv[f] = x
        self.faces.append((self.vert[f], self.vert[p], vertex))
        self.length += 1
        self._use(f)
        self._use(p)
        self._close([f, p, x])

    def _walk(self, start: int, offset: int, length: int) -> int:
        back = length - offset
        self.walked += min(offset, back)
        if self.walked > self.budget:
            raise LimitExceededError("connectivity SPLIT/MERGE offsets exceed the decoder's walk budget")
        s = start
        if offset <= back:
            for _ in range(offset):
                s = self.nxt[s]
        else:
            for _ in range(back):
                s = self.prv[s]
        return s

    def _join(self, s: int, free_a: int) -> tuple[int, int]:
        """The face (focus, predecessor, slot s's vertex), splitting s into s (A) and a new B."""
        f = self.head
        p = self.prv[f]
        if not 0 <= free_a <= self.free[s] - 2:
            raise CorruptStreamError("connectivity SPLIT/MERGE free count out of range")
        self._face(f, p, s)
        b = self._slot(self.vert[s], self.free[s] - 2 - free_a)
        self.free[s] = free_a
        nb = self.nxt[s]
        self.nxt[s], self.prv[f] = f, s
        self.prv[b], self.nxt[b] = p, nb
        self.nxt[p], self.prv[nb] = b, b
        self._use(f)
        self._use(p)
        return s, b

    def split(self, offset: int, free_a: int) -> None:
        """SPLIT: join the focus to the slot ``offset`` steps after it in the current list."""
        n = self.length
        if not 2 <= offset <= n - 3:
            raise CorruptStreamError("connectivity SPLIT offset out of range")
        f = self.head
        p = self.prv[f]
        a, b = self._join(self._walk(f, offset, n), free_a)
        rest = [b, n - offset]
        self._close_list([b, p], rest)
        if rest[1]:
            self.stack.append(rest)
        self.length = offset + 1
        self._close([f, a])

    def merge(self, depth: int, offset: int, free_a: int) -> None:
        """MERGE: join the focus to a slot of the stacked list ``depth`` below the top."""
        if not 0 <= depth < len(self.stack):
            raise CorruptStreamError("connectivity MERGE refers to a list not on the stack")
        other_head, other_length = self.stack.pop(len(self.stack) - 1 - depth)
        if not 0 <= offset < other_length:
            raise CorruptStreamError("connectivity MERGE offset out of range")
        f = self.head
        p = self.prv[f]
        a, b = self._join(self._walk(other_head, offset, other_length), free_a)
        self.length += other_length + 1
        self._close([f, p, a, b])

    def _use(self, s: int) -> None:
        self.free[s] -= 1
        if self.free[s] < 0:
            raise CorruptStreamError("connectivity valence exhausted (negative free count)")

    def _close(self, candidates: list[int]) -> None:
        """Close the current list's full slots, then take the next list if it is used up."""
        current = [self.head, self.length]
        self._close_list(candidates, current)
        self.head, self.length = current
        self._settle()

    def _close_list(self, candidates: list[int], lst: list[int]) -> None:
        """Close every slot of ``lst`` (``[head, length]``) whose free count is zero, FIFO."""
        queue = deque(candidates)
        while queue and lst[1]:
            v = queue.popleft()
            if not self.alive[v] or self.free[v]:
                continue
            p, n = self.prv[v], self.nxt[v]
            self._face(v, p, n)
            self.alive[v] = False
            if lst[1] == 3:
                if self.free[p] or self.free[n]:
                    raise CorruptStreamError("connectivity triangle closed with free edges left")
                self.alive[p] = self.alive[n] = False
                lst[0], lst[1] = -1, 0
                return
            self.nxt[p], self.prv[n] = n, p
            lst[1] -= 1
            if lst[0] == v:
                lst[0] = n
            self._use(p)
            self._use(n)
            queue.append(p)
            queue.append(n)

    def _settle(self) -> None:
        while not self.length and self.stack:
            self.head, self.length = self.stack.pop()

    @property
    def active(self) -> bool:
        return self.length > 0


# --------------------------------------------------------------------------- symbol models

class _Models:
    """Adaptive probability tables of one payload, and the symbol codes that use them."""

    def __init__(self) -> None:
        self.component = new_probs(1)
        self.op = new_probs(3 * OP_CONTEXTS)
        self.valence = new_probs(VALENCE_CONTEXTS << VALENCE_TREE_BITS)
        self.valence_tail = new_probs(EG_CONTEXTS)
        self.dummy = new_probs(EG_CONTEXTS)
        self.offset = new_probs(EG_CONTEXTS)
        self.depth = new_probs(EG_CONTEXTS)
        self.free_a = new_probs(EG_CONTEXTS)
        self.vertex_delta = (new_probs(EG_CONTEXTS), new_probs(1))
        self.face_delta = (new_probs(EG_CONTEXTS), new_probs(1))
        self.rotation = new_probs(2)
        self.valence_context = 1

    def _valence_seen(self, valence: int) -> None:
        self.valence_context = 0 if valence < 6 else (1 if valence == 6 else 2)

    def put_op(self, enc: BitEncoder, context: int, op: int) -> None:
        base = 3 * context
        enc.bit(self.op, base, int(op != OP_ADD))
        if op != OP_ADD:
            enc.bit(self.op, base + 1, int(op != OP_DUMMY))
            if op != OP_DUMMY:
                enc.bit(self.op, base + 2, int(op == OP_MERGE))

    def get_op(self, dec: BitDecoder, context: int) -> int:
        base = 3 * context
        if not dec.bit(self.op, base):
            return OP_ADD
        if not dec.bit(self.op, base + 1):
            return OP_DUMMY
        return OP_MERGE if dec.bit(self.op, base + 2) else OP_SPLIT

    def put_valence(self, enc: BitEncoder, valence: int) -> None:
        value = valence - 2
        base = self.valence_context << VALENCE_TREE_BITS
        leaf = min(value, VALENCE_ESCAPE)
        node = 1
        for i in range(VALENCE_TREE_BITS - 1, -1, -1):
            bit = (leaf >> i) & 1
            enc.bit(self.valence, base + node, bit)
            node = 2 * node + bit
        if leaf == VALENCE_ESCAPE:
            _put_eg(enc, self.valence_tail, value - VALENCE_ESCAPE)
        self._valence_seen(valence)

    def get_valence(self, dec: BitDecoder) -> int:
        base = self.valence_context << VALENCE_TREE_BITS
        node = 1
        for _ in range(VALENCE_TREE_BITS):
            node = 2 * node + dec.bit(self.valence, base + node)
        value = node - (1 << VALENCE_TREE_BITS)
        if value == VALENCE_ESCAPE:
            value += _get_eg(dec, self.valence_tail)
        self._valence_seen(value + 2)
        return value + 2

    def put_rotation(self, enc: BitEncoder, rotation: int) -> None:
        enc.bit(self.rotation, 0, int(rotation != 0))
        if rotation:
            enc.bit(self.rotation, 1, rotation - 1)

    def get_rotation(self, dec: BitDecoder) -> int:
        if not dec.bit(self.rotation, 0):
            return 0
        return 1 + dec.bit(self.rotation, 1)


def _put_signed(enc: BitEncoder, model: tuple[np.ndarray, np.ndarray], value: int) -> None:
    """Exp-Golomb magnitude, then (if non-zero) an adaptive sign bit, 1 = negative."""
    _put_eg(enc, model[0], abs(value))
    if value:
        enc.bit(model[1], 0, int(value < 0))


def _get_signed(dec: BitDecoder, model: tuple[np.ndarray, np.ndarray]) -> int:
    magnitude = _get_eg(dec, model[0])
    return -magnitude if magnitude and dec.bit(model[1], 0) else magnitude


def _put_eg(enc: BitEncoder, probs: np.ndarray, value: int) -> None:
    """Exp-Golomb code of ``value >= 0``: adaptive unary prefix n, then n direct bits."""
    n = (value + 1).bit_length() - 1
    for i in range(n):
        enc.bit(probs, min(i, EG_CONTEXTS - 1), 1)
    enc.bit(probs, min(n, EG_CONTEXTS - 1), 0)
    enc.direct(value + 1 - (1 << n), n)


def _get_eg(dec: BitDecoder, probs: np.ndarray) -> int:
    """Inverse of ``_put_eg``; a prefix longer than EG_MAX_PREFIX is corrupt."""
    n = 0
    while dec.bit(probs, min(n, EG_CONTEXTS - 1)):
        n += 1
        if n > EG_MAX_PREFIX:
            raise CorruptStreamError("connectivity exp-Golomb prefix too long")
    return (1 << n) - 1 + dec.direct(n)


# --------------------------------------------------------------------------- encoder

class _ClosedMesh:
    """The fast-path faces plus dummy fans, with half-edge lookups for the encoder."""

    def __init__(self, faces: np.ndarray, n_vertices: int, n_dummies: int) -> None:
        self.n_real = n_vertices
        self.n = n_vertices + n_dummies
        keys = (faces * self.n + np.roll(faces, -1, axis=1)).ravel().tolist()
        self.third = dict(zip(keys, np.roll(faces, -2, axis=1).ravel().tolist()))
        self.face_of = dict(zip(keys, np.repeat(np.arange(len(faces)), 3).tolist()))
        self.valence = np.bincount(faces.ravel(), minlength=self.n).tolist()
        self.decoded = bytearray(len(faces))
        self.visited = bytearray(self.n)

    def next_around(self, x: int, a: int) -> int:
        """The neighbour after ``a`` counter-clockwise around ``x``."""
        return self.third[x * self.n + a]


class _EncoderTraversal(_Traversal):
    """The traversal plus, per vertex, its slots (the encoder must tell copies apart)."""

    def __init__(self, budget: int) -> None:
        super().__init__(budget)
        self.copies: dict[int, list[int]] = {}

    def _slot(self, vertex: int, free: int) -> int:
        s = super()._slot(vertex, free)
        self.copies.setdefault(vertex, []).append(s)
        return s


def _encode_component(mesh: _ClosedMesh, start: tuple[int, int, int], n_faces: int,
                      budget: int) -> tuple[list[tuple], list[int], list[int], int] | None:
    """Drive the traversal over one component of ``n_faces`` faces (dummy fans included).

    Returns the symbols, the real vertices in visiting order, each one's reference vertex
    for the permutation (-1: none) and the walk cost; or None if the traversal does not
    reproduce exactly the component's faces (or exceeds ``budget``), which sends the
    component to the fallback, so that valid input never fails."""
    m = _EncoderTraversal(budget)
    val, n, real = mesh.valence, mesh.n, mesh.n_real
    symbols: list[tuple] = [("S", tuple(val[v] for v in start))]
    visit: list[int] = list(start)
    refs: list[int] = [-1, start[0], start[0]]
    checked = 0
    try:
        for v in start:
            mesh.visited[v] = 1
        m.start(start, symbols[0][1])
        while True:
            for a, b, c in m.faces[checked:]:
                fid = mesh.face_of.get(a * n + b)
                if fid is None or mesh.third[a * n + b] != c or mesh.decoded[fid]:
                    return None
                mesh.decoded[fid] = 1
            checked = len(m.faces)
            if checked > n_faces:
                return None
            if not m.active:
                break
            f = m.head
            vf, vp = m.vert[f], m.vert[m.prv[f]]
            x = mesh.third[vf * n + vp]
            context = 0 if m.free[f] == 1 else 1
            if not mesh.visited[x]:
                mesh.visited[x] = 1
                if x < real:
                    visit.append(x)
                    refs.append(vp if vp < real else vf)
                symbols.append(("A" if x < real else "D", context, val[x]))
                m.add(x, val[x])
                continue
            s = _find_slot(mesh, m, x, vp)
            free_a = _sector_free(mesh, x, m.vert[m.prv[s]], vf) if s >= 0 else -1
            if free_a < 0:
                return None
            offset = _offset_in_current(m, s)
            if offset is not None:
                symbols.append(("P", context, offset, free_a))
                m.split(offset, free_a)
                continue
            place = _place_in_stack(m, s)
            if place is None:
                return None
            symbols.append(("M", context, place[0], place[1], free_a))
            m.merge(place[0], place[1], free_a)
    except (CorruptStreamError, LimitExceededError, KeyError):
        return None
    if checked != n_faces:
        return None
    return symbols, visit, refs, m.walked


def _find_slot(mesh: _ClosedMesh, m: _EncoderTraversal, x: int, vp: int) -> int:
    """The live slot of ``x`` whose undecoded sector holds the face (x, focus, vp), or -1.

    Walks counter-clockwise around ``x`` from that face to the first decoded face; the
    neighbour ``a`` there is the vertex after the wanted slot on its list."""
    a = vp
    for _ in range(mesh.valence[x] + 1):
        if mesh.decoded[mesh.face_of[x * mesh.n + a]]:
            for s in m.copies.get(x, ()):
                if m.alive[s] and m.vert[m.nxt[s]] == a:
                    return s
            return -1
        a = mesh.next_around(x, a)
    return -1


def _sector_free(mesh: _ClosedMesh, x: int, start: int, stop: int) -> int:
    """Edges of ``x`` strictly between neighbours ``start`` and ``stop`` (CCW), or -1."""
    a, count = start, 0
    for _ in range(mesh.valence[x] + 1):
        a = mesh.next_around(x, a)
        if a == stop:
            return count
        count += 1
    return -1


def _offset_in_current(m: _Traversal, s: int) -> int | None:
    """Forward distance from the focus to slot ``s`` if it is on the current list."""
    n = m.length
    fw = bw = m.head
    for step in range(1, n // 2 + 1):
        fw, bw = m.nxt[fw], m.prv[bw]
        if fw == s:
            return step
        if bw == s:
            return n - step
    return None


def _place_in_stack(m: _Traversal, s: int) -> tuple[int, int] | None:
    """(depth below the top, offset from that list's head) of slot ``s`` on the stack."""
    heads = {h: i for i, (h, _) in enumerate(m.stack)}
    v = s
    for t in range(len(m.vert) + 1):
        if v in heads:
            i = heads[v]
            return len(m.stack) - 1 - i, (m.stack[i][1] - t) % m.stack[i][1]
        v = m.nxt[v]
    return None


def _bits_for(count: int) -> int:
    """Width of a fixed-width field holding values ``0 .. count-1``."""
    return max(count - 1, 0).bit_length()


def _as_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    faces = np.asarray(faces)
    if faces.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise InvalidSequenceError(f"faces must be an (F, 3) integer array, got {faces.shape} {faces.dtype}")
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if faces.min() < 0 or faces.max() >= n_vertices:
        raise InvalidSequenceError(f"face indices must lie in [0, {n_vertices - 1}]")
    return faces


def _traverse(canonical: np.ndarray, n_vertices: int,
              budget: int) -> tuple[list[list[tuple]], list[int], list[int], np.ndarray]:
    """Valence-code the fast path of ``canonical``, one component at a time, in the order
    of each component's first canonical face (which is its start triangle).

    Returns each component's symbols, the visited real vertices, their permutation
    references, and the indices of the canonical faces left to the fallback."""
    fast = np.flatnonzero(_fast_path(canonical, n_vertices))
    closed, n_dummies = _close_boundaries(canonical[fast], n_vertices)
    mesh = _ClosedMesh(closed, n_vertices, n_dummies)
    _, label = connected_components(coo_matrix(
        (np.ones(2 * len(closed), dtype=np.int8),
         (closed[:, [0, 1]].ravel(), closed[:, [1, 2]].ravel())), shape=(mesh.n, mesh.n)), directed=False)
    face_label = label[closed[:, 0]]
    comp_faces = np.bincount(face_label, minlength=mesh.n)
    real_label = face_label[:len(fast)]
    fallback = np.ones(len(canonical), dtype=bool)
    fallback[fast] = False
    components, visit, refs = [], [], []
    for first in np.sort(np.unique(real_label, return_index=True)[1]):
        comp = real_label[first]
        coded = _encode_component(mesh, tuple(int(v) for v in closed[first]), int(comp_faces[comp]), budget)
        if coded is None:
            fallback[fast[real_label == comp]] = True
            continue
        symbols, comp_visit, comp_refs, walked = coded
        budget -= walked
        components.append(symbols)
        visit += comp_visit
        refs += comp_refs
    return components, visit, refs, np.flatnonzero(fallback)


def encode_connectivity(faces: np.ndarray, n_vertices: int,
                        keep_face_order: bool) -> tuple[bytes, Connectivity]:
    """Code ``faces`` over ``n_vertices`` vertices; returns the payload and what
    ``decode_connectivity`` will return for it."""
    n_vertices = int(n_vertices)
    faces = _as_faces(faces, n_vertices)
    n_faces = len(faces)
    canonical, position = _canonical_faces(faces)
    components, visit, refs, fallback_ids = _traverse(canonical, n_vertices, _walk_budget(n_vertices, n_faces))

    visit_arr = np.asarray(visit, dtype=np.int64)
    reached = np.zeros(n_vertices, dtype=bool)
    reached[visit_arr] = True
    order = np.concatenate([visit_arr, np.flatnonzero(~reached)]).astype(np.int64)
    rank_of = np.empty(n_vertices, dtype=np.int64)
    rank_of[order] = np.arange(n_vertices)
    vertex_deltas = visit_arr - _delta_bases(visit_arr, np.asarray(refs, dtype=np.int64))
    nbits = _bits_for(n_vertices)
    vertex_delta = _delta_is_cheaper(vertex_deltas, nbits)
    if keep_face_order:
        rotation = _face_rotations(faces, canonical[position])
        face_deltas = np.diff(position, prepend=-1) - 1
        fbits = _bits_for(n_faces)
        face_delta = _delta_is_cheaper(face_deltas, fbits)
    flags = ((FLAG_KEEP_FACE_ORDER if keep_face_order else 0)
             | (FLAG_PERMUTATION_DELTA if vertex_delta else 0)
             | (FLAG_FACE_ORDER_DELTA if keep_face_order and face_delta else 0))

    enc = BitEncoder(4 * (n_vertices + n_faces) + 64)
    models = _Models()
    for symbols in components:
        enc.bit(models.component, 0, 1)
        _put_component(enc, models, symbols)
    enc.bit(models.component, 0, 0)
    for v, d in zip(visit, vertex_deltas.tolist()):
        if vertex_delta:
            _put_signed(enc, models.vertex_delta, d)
        else:
            enc.direct(v, nbits)
    for r in rank_of[canonical[fallback_ids]].ravel().tolist():
        enc.direct(r, nbits)
    if keep_face_order:
        for pos, d, rot in zip(position.tolist(), face_deltas.tolist(), rotation.tolist()):
            if face_delta:
                _put_signed(enc, models.face_delta, d)
            else:
                enc.direct(pos, fbits)
            models.put_rotation(enc, rot)
    payload = bytes([flags]) + enc.finish()
    out_faces = faces.copy() if keep_face_order else canonical
    return payload, Connectivity(order=order, faces=out_faces)


def _delta_is_cheaper(deltas: np.ndarray, nbits: int) -> bool:
    """Encoder's choice: signed exp-Golomb deltas if their static length beats fixed width."""
    n = np.floor(np.log2(np.abs(deltas).astype(np.float64) + 1)).astype(np.int64)
    return int((2 * n + 1).sum()) + np.count_nonzero(deltas) < len(deltas) * nbits


def _delta_bases(visit: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """Original index each visited vertex's index is coded against: its reference vertex,
    or (for a component's first vertex) the previous visited vertex, 0 for the very first."""
    base = refs.copy()
    starts = np.flatnonzero(refs < 0)
    base[starts] = np.where(starts > 0, visit[np.maximum(starts - 1, 0)], 0)
    return base


def _put_component(enc: BitEncoder, models: _Models, symbols: list[tuple]) -> None:
    for sym in symbols:
        kind = sym[0]
        if kind == "S":
            for valence in sym[1]:
                models.put_valence(enc, valence)
        elif kind == "A":
            models.put_op(enc, sym[1], OP_ADD)
            models.put_valence(enc, sym[2])
        elif kind == "D":
            models.put_op(enc, sym[1], OP_DUMMY)
            _put_eg(enc, models.dummy, sym[2] - 3)
        elif kind == "P":
            models.put_op(enc, sym[1], OP_SPLIT)
            _put_eg(enc, models.offset, sym[2] - 2)
            _put_eg(enc, models.free_a, sym[3])
        else:
            models.put_op(enc, sym[1], OP_MERGE)
            _put_eg(enc, models.depth, sym[2])
            _put_eg(enc, models.offset, sym[3])
            _put_eg(enc, models.free_a, sym[4])


# --------------------------------------------------------------------------- decoder

def decode_connectivity(payload: bytes, n_vertices: int, n_faces: int) -> Connectivity:
    """Decode a connectivity payload for ``n_vertices`` vertices and ``n_faces`` faces."""
    n_vertices, n_faces = int(n_vertices), int(n_faces)
    if n_vertices < 0 or n_faces < 0:
        raise CorruptStreamError("negative vertex or face count")
    if len(payload) < 1:
        raise CorruptStreamError("connectivity payload is empty")
    flags = payload[0]
    if flags & ~_KNOWN_FLAGS or (flags & FLAG_FACE_ORDER_DELTA and not flags & FLAG_KEEP_FACE_ORDER):
        raise CorruptStreamError(f"connectivity payload has invalid flags 0x{flags:02x}")
    dec = BitDecoder(payload[1:])
    models = _Models()
    m = _Traversal(_walk_budget(n_vertices, n_faces))
    refs: list[int] = []
    n_dummies = 0
    face_limit = 4 * n_faces

    def new_real(ref: int) -> int:
        rank = len(refs)
        if rank >= n_vertices:
            raise CorruptStreamError("connectivity traversal visits more vertices than the mesh has")
        refs.append(ref)
        return rank

    while dec.bit(models.component, 0):
        if len(m.faces) >= face_limit:
            raise CorruptStreamError("connectivity traversal produces more faces than the mesh has")
        valences = tuple(models.get_valence(dec) for _ in range(3))
        a = new_real(-1)
        start = (a, new_real(a), new_real(a))
        m.start(start, valences)
        while m.active:
            f = m.head
            context = 0 if m.free[f] == 1 else 1
            op = models.get_op(dec, context)
            if op == OP_ADD:
                vf, vp = m.vert[f], m.vert[m.prv[f]]
                m.add(new_real(vp if vp >= 0 else vf), models.get_valence(dec))
            elif op == OP_DUMMY:
                n_dummies += 1
                if n_dummies > n_faces:
                    raise CorruptStreamError("connectivity traversal has more boundary loops than faces")
                m.add(-n_dummies, _get_eg(dec, models.dummy) + 3)
            elif op == OP_SPLIT:
                offset = _get_eg(dec, models.offset) + 2
                m.split(offset, _get_eg(dec, models.free_a))
            else:
                depth = _get_eg(dec, models.depth)
                offset = _get_eg(dec, models.offset)
                m.merge(depth, offset, _get_eg(dec, models.free_a))
            if len(m.faces) > face_limit:
                raise CorruptStreamError("connectivity traversal produces more faces than the mesh has")

    tg = np.asarray(m.faces, dtype=np.int64).reshape(-1, 3)
    tg = tg[np.all(tg >= 0, axis=1)]
    if len(tg) > n_faces:
        raise CorruptStreamError("connectivity traversal produces more faces than the mesh has")
    visited = len(refs)
    nbits = _bits_for(n_vertices)
    visit = np.empty(visited, dtype=np.int64)
    used = np.zeros(n_vertices, dtype=bool)
    for rank in range(visited):
        if flags & FLAG_PERMUTATION_DELTA:
            ref = refs[rank]
            base = int(visit[ref]) if ref >= 0 else (int(visit[rank - 1]) if rank else 0)
            v = base + _get_signed(dec, models.vertex_delta)
        else:
            v = dec.direct(nbits)
        if not 0 <= v < n_vertices or used[v]:
            raise CorruptStreamError("connectivity vertex permutation is not a permutation")
        used[v] = True
        visit[rank] = v
    order = np.concatenate([visit, np.flatnonzero(~used)]).astype(np.int64)
    n_fallback = n_faces - len(tg)
    if n_fallback and not n_vertices:
        raise CorruptStreamError("connectivity fallback faces in a mesh without vertices")
    fallback = np.array([dec.direct(nbits) for _ in range(3 * n_fallback)], dtype=np.int64).reshape(-1, 3)
    if fallback.size and fallback.max() >= n_vertices:
        raise CorruptStreamError("connectivity fallback face refers to a vertex beyond the mesh")
    canonical, _ = _canonical_faces(order[np.concatenate([tg, fallback])])
    if flags & FLAG_KEEP_FACE_ORDER:
        fbits = _bits_for(n_faces)
        position = np.empty(n_faces, dtype=np.int64)
        rotation = np.empty(n_faces, dtype=np.int64)
        previous = -1
        for i in range(n_faces):
            if flags & FLAG_FACE_ORDER_DELTA:
                previous += 1 + _get_signed(dec, models.face_delta)
            else:
                previous = dec.direct(fbits)
            if not 0 <= previous < n_faces:
                raise CorruptStreamError("connectivity face position beyond the face count")
            position[i] = previous
            rotation[i] = models.get_rotation(dec)
        if n_faces and np.bincount(position, minlength=n_faces).max() > 1:
            raise CorruptStreamError("connectivity face order is not a permutation")
        faces = canonical[position]
        faces = faces[np.arange(n_faces)[:, None], (np.arange(3)[None, :] + rotation[:, None]) % 3]
    else:
        faces = canonical
    dec.check()
    return Connectivity(order=order, faces=np.ascontiguousarray(faces, dtype=np.int64))
