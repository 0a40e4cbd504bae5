"""The connectivity encoder (informative): what the encoder chooses and how it drives
the normative traversal of ``connectivity``.

Which canonical faces go through valence coding (the *fast path*: manifold,
consistently oriented, non-degenerate; ``_fast_path``, ``_extra_fans`` at non-manifold
vertices), the dummy vertices that close boundary loops, the order in which components
and each vertex's sectors are walked, and the cheaper of fixed-width and delta coding
for the permutation and the face order.  The decoder needs none of it: it reads what
these choices produced through ``connectivity``'s state machine and symbol codes.
"""

from __future__ import annotations

import numpy as np

from .arrays import isin, unique
from .connectivity import (FLAG_FACE_ORDER_DELTA, FLAG_KEEP_FACE_ORDER, FLAG_PERMUTATION_DELTA, OP_ADD, OP_DUMMY,
                           OP_MERGE, OP_SPLIT, P_COMPONENT, P_DEPTH, P_DUMMY, P_FD_MAG, P_FD_SIGN, P_FREE_A,
                           P_OFFSET, P_ROT, P_VD_MAG, P_VD_SIGN, S_ALIVE, S_FREE, S_NXT, S_PRV, S_VERT, START,
                           T_FACES, T_HEAD, T_LENGTH, T_SLOTS, T_STACK, T_WALKED, Connectivity, _add, _bits_for,
                           _face_rotations, _merge, _new_probs, _new_traversal, _put_eg, _put_op, _put_signed,
                           _put_valence, _reset, _split, _start, _walk_budget, canonical_faces)
from .errors import InvalidSequenceError
from .kernels import njit
from .rangecoder import BitEncoder, encode_bit, encode_direct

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
    _, _, inverse, counts = unique(lo * n_vertices + hi)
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
    label = _component_labels(a, b, 3 * k)
    size = np.bincount(label)
    vertex = f.ravel()
    rank = np.lexsort((label, -size[label], vertex))
    first = np.ones(3 * k, dtype=bool)
    first[1:] = vertex[rank[1:]] != vertex[rank[:-1]]
    best = np.empty(n_vertices, dtype=np.int64)
    best[vertex[rank[first]]] = label[rank[first]]
    extra = label != best[vertex]
    return ids[np.unique(np.flatnonzero(extra) // 3)]


def _component_labels(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """The connected component of each of ``n`` nodes joined by the edges ``a[i] - b[i]``."""
    from scipy.sparse import coo_matrix          # imported here: only the encoder needs scipy
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _close_boundaries(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, int]:
    """Append one dummy vertex (numbered from ``n_vertices``) per boundary loop with its fan."""
    if not len(faces):
        return faces.reshape(0, 3), 0
    tail, head = faces.ravel(), np.roll(faces, -1, axis=1).ravel()
    key = tail * n_vertices + head
    boundary = ~isin(head * n_vertices + tail, key)
    bt, bh = tail[boundary], head[boundary]
    if not len(bt):
        return faces, 0
    label = _component_labels(bt, bh, n_vertices)
    loops, _, dense, _ = unique(label[bt])
    dummy = n_vertices + dense
    return np.concatenate([faces, np.stack([bh, bt, dummy], axis=1)]), len(loops)


# --------------------------------------------------------------------------- encoder kernels

@njit(cache=True)
def _half_edge(indptr, nbr, a, b):
    """Index of the half-edge ``a -> b`` (the last one, should it repeat), or -1."""
    lo, hi = indptr[a], indptr[a + 1]
    first = lo
    while lo < hi:
        mid = (lo + hi) >> 1
        if nbr[mid] <= b:
            lo = mid + 1
        else:
            hi = mid
    return lo - 1 if lo > first and nbr[lo - 1] == b else -1


@njit(cache=True)
def _find_slot(slots, indptr, nbr, third, face, valence, decoded, first_copy, next_copy, x, vp):
    """The live slot of ``x`` whose undecoded sector holds the face (x, focus, vp), or -1.

    Walks counter-clockwise around ``x`` from that face to the first decoded face; the
    neighbour ``a`` there is the vertex after the wanted slot on its list."""
    a = vp
    for _ in range(valence[x] + 1):
        e = _half_edge(indptr, nbr, x, a)
        if e < 0:
            return -1
        if decoded[face[e]]:
            s = first_copy[x]
            while s >= 0:
                if slots[S_ALIVE, s] and slots[S_VERT, slots[S_NXT, s]] == a:
                    return s
                s = next_copy[s]
            return -1
        a = third[e]
    return -1


@njit(cache=True)
def _sector_free(indptr, nbr, third, valence, x, start, stop):
    """Edges of ``x`` strictly between neighbours ``start`` and ``stop`` (CCW), or -1."""
    a, count = start, 0
    for _ in range(valence[x] + 1):
        e = _half_edge(indptr, nbr, x, a)
        if e < 0:
            return -1
        a = third[e]
        if a == stop:
            return count
        count += 1
    return -1


@njit(cache=True)
def _offset_in_current(t, s):
    """Forward distance from the focus to slot ``s`` if it is on the current list, or -1."""
    slots, st = t[0], t[4]
    n = st[T_LENGTH]
    fw = bw = st[T_HEAD]
    for step in range(1, n // 2 + 1):
        fw, bw = slots[S_NXT, fw], slots[S_PRV, bw]
        if fw == s:
            return step
        if bw == s:
            return n - step
    return -1


@njit(cache=True)
def _place_in_stack(t, s, mark):
    """(depth below the top, offset from that list's head) of slot ``s`` on the stack, or
    (-1, -1); ``mark`` is an all -1 scratch array over the slots, left so."""
    slots, _, stack, _, st = t
    k = st[T_STACK]
    for i in range(k):
        mark[stack[i, 0]] = i
    depth = offset = -1
    v = s
    for step in range(st[T_SLOTS] + 1):
        i = mark[v]
        if i >= 0:
            depth, offset = k - 1 - i, (stack[i, 1] - step) % stack[i, 1]
            break
        v = slots[S_NXT, v]
    for i in range(k):
        mark[stack[i, 0]] = -1
    return depth, offset


@njit(cache=True)
def _link_copies(slots, first_copy, last_copy, next_copy, lo, hi):
    """Append slots ``lo .. hi-1`` to their vertices' lists of copies."""
    for s in range(lo, hi):
        v = slots[S_VERT, s]
        next_copy[s] = -1
        if first_copy[v] < 0:
            first_copy[v] = s
        else:
            next_copy[last_copy[v]] = s
        last_copy[v] = s


@njit(cache=True)
def _encode_component(t, closed, indptr, nbr, third, face, valence, n_real, first, n_faces,
                      decoded, visited, first_copy, last_copy, next_copy, mark,
                      symbols, n_symbols, visit, refs, n_visit):
    """Drive the traversal over the component of closed face ``first`` (``n_faces`` faces,
    dummy fans included), appending its symbols and its real vertices in visiting order
    with their permutation references (-1: none).

    Returns ``(ok, n_symbols, n_visit)``.  ``ok`` is False if the traversal does not
    reproduce exactly the component's faces (or exceeds the walk budget), which sends the
    component to the fallback, so that valid input never fails."""
    slots, faces, _, _, st = t
    v0, v1, v2 = closed[first, 0], closed[first, 1], closed[first, 2]
    if n_symbols >= len(symbols) or n_visit + 3 > len(visit):
        return False, n_symbols, n_visit
    row = symbols[n_symbols]
    row[0], row[1], row[2], row[3], row[4] = START, 0, valence[v0], valence[v1], valence[v2]
    n_symbols += 1
    visit[n_visit], visit[n_visit + 1], visit[n_visit + 2] = v0, v1, v2
    refs[n_visit], refs[n_visit + 1], refs[n_visit + 2] = -1, v0, v0
    n_visit += 3
    visited[v0] = visited[v1] = visited[v2] = 1
    if _start(t, v0, v1, v2, valence[v0], valence[v1], valence[v2]):
        return False, n_symbols, n_visit
    _link_copies(slots, first_copy, last_copy, next_copy, 0, st[T_SLOTS])
    checked = 0
    while True:
        for i in range(checked, st[T_FACES]):
            e = _half_edge(indptr, nbr, faces[i, 0], faces[i, 1])
            if e < 0 or third[e] != faces[i, 2] or decoded[face[e]]:
                return False, n_symbols, n_visit
            decoded[face[e]] = 1
        checked = st[T_FACES]
        if checked > n_faces:
            return False, n_symbols, n_visit
        if not st[T_LENGTH]:
            break
        f = st[T_HEAD]
        vf, vp = slots[S_VERT, f], slots[S_VERT, slots[S_PRV, f]]
        e = _half_edge(indptr, nbr, vf, vp)
        if e < 0 or n_symbols >= len(symbols):
            return False, n_symbols, n_visit
        x = third[e]
        row = symbols[n_symbols]
        n_symbols += 1
        row[1] = 0 if slots[S_FREE, f] == 1 else 1
        row[3] = row[4] = 0
        before = st[T_SLOTS]
        if not visited[x]:
            visited[x] = 1
            if x < n_real:
                if n_visit >= len(visit):
                    return False, n_symbols, n_visit
                visit[n_visit] = x
                refs[n_visit] = vp if vp < n_real else vf
                n_visit += 1
            row[0], row[2] = OP_ADD if x < n_real else OP_DUMMY, valence[x]
            err = _add(t, x, valence[x])
        else:
            s = _find_slot(slots, indptr, nbr, third, face, valence, decoded, first_copy, next_copy, x, vp)
            if s < 0:
                return False, n_symbols, n_visit
            free_a = _sector_free(indptr, nbr, third, valence, x, slots[S_VERT, slots[S_PRV, s]], vf)
            if free_a < 0:
                return False, n_symbols, n_visit
            offset = _offset_in_current(t, s)
            if offset >= 0:
                row[0], row[2], row[3] = OP_SPLIT, offset, free_a
                err = _split(t, offset, free_a)
            else:
                depth, offset = _place_in_stack(t, s, mark)
                if depth < 0:
                    return False, n_symbols, n_visit
                row[0], row[2], row[3], row[4] = OP_MERGE, depth, offset, free_a
                err = _merge(t, depth, offset, free_a)
        if err:
            return False, n_symbols, n_visit
        _link_copies(slots, first_copy, last_copy, next_copy, before, st[T_SLOTS])
    return checked == n_faces, n_symbols, n_visit


@njit(cache=True)
def _encode_components(closed, indptr, nbr, third, face, valence, n_real, firsts, sizes, budget):
    """Traverse each component (first closed face ``firsts[c]``, ``sizes[c]`` faces) in
    turn, the walk budget shrinking by what each coded component used.

    Returns the symbols of the coded components, their real vertices in visiting order
    with permutation references, and which components were coded."""
    n = len(valence)
    capacity = len(closed) + 8
    t = _new_traversal(capacity, budget)
    slots, _, _, _, st = t
    decoded = np.zeros(len(closed), np.uint8)
    visited = np.zeros(n, np.uint8)
    first_copy = np.full(n, -1, np.int64)
    last_copy = np.full(n, -1, np.int64)
    next_copy = np.empty(slots.shape[1], np.int64)
    mark = np.full(slots.shape[1], -1, np.int64)
    symbols = np.empty((len(closed) + len(firsts), 5), np.int64)
    visit = np.empty(n_real, np.int64)
    refs = np.empty(n_real, np.int64)
    coded = np.zeros(len(firsts), np.bool_)
    n_symbols = n_visit = 0
    for c in range(len(firsts)):
        _reset(t, budget)
        ok, more_symbols, more_visit = _encode_component(
            t, closed, indptr, nbr, third, face, valence, n_real, firsts[c], sizes[c], decoded, visited,
            first_copy, last_copy, next_copy, mark, symbols, n_symbols, visit, refs, n_visit)
        for s in range(st[T_SLOTS]):
            first_copy[slots[S_VERT, s]] = -1
        if ok:
            coded[c] = True
            budget -= st[T_WALKED]
            n_symbols, n_visit = more_symbols, more_visit
    return symbols[:n_symbols], visit[:n_visit], refs[:n_visit], coded


@njit(cache=True)
def _write_traversal(state, out, probs, symbols):
    """Code the symbol rows of ``_encode_components`` (section 5.4)."""
    context = 1
    for i in range(len(symbols)):
        kind, ctx, a, b, c = symbols[i, 0], symbols[i, 1], symbols[i, 2], symbols[i, 3], symbols[i, 4]
        if kind == START:
            encode_bit(state, out, probs, P_COMPONENT, 1)
            context = _put_valence(state, out, probs, context, a)
            context = _put_valence(state, out, probs, context, b)
            context = _put_valence(state, out, probs, context, c)
            continue
        _put_op(state, out, probs, ctx, kind)
        if kind == OP_ADD:
            context = _put_valence(state, out, probs, context, a)
        elif kind == OP_DUMMY:
            _put_eg(state, out, probs, P_DUMMY, a - 3)
        elif kind == OP_SPLIT:
            _put_eg(state, out, probs, P_OFFSET, a - 2)
            _put_eg(state, out, probs, P_FREE_A, b)
        else:
            _put_eg(state, out, probs, P_DEPTH, a)
            _put_eg(state, out, probs, P_OFFSET, b)
            _put_eg(state, out, probs, P_FREE_A, c)
    encode_bit(state, out, probs, P_COMPONENT, 0)


@njit(cache=True)
def _write_signed(state, out, probs, table, sign, values):
    for v in values:
        _put_signed(state, out, probs, table, sign, v)


@njit(cache=True)
def _write_direct(state, out, values, nbits):
    for v in values:
        encode_direct(state, out, v, nbits)


@njit(cache=True)
def _write_face_order(state, out, probs, position, deltas, rotation, delta, fbits):
    for i in range(len(position)):
        if delta:
            _put_signed(state, out, probs, P_FD_MAG, P_FD_SIGN, deltas[i])
        else:
            encode_direct(state, out, position[i], fbits)
        encode_bit(state, out, probs, P_ROT, 1 if rotation[i] else 0)
        if rotation[i]:
            encode_bit(state, out, probs, P_ROT + 1, rotation[i] - 1)


# --------------------------------------------------------------------------- encoder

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
              budget: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Valence-code the fast path of ``canonical``, one component at a time, in the order
    of each component's first canonical face (which is its start triangle).

    Returns the symbol rows, the visited real vertices, their permutation references, and
    the indices of the canonical faces left to the fallback."""
    fast = np.flatnonzero(_fast_path(canonical, n_vertices))
    closed, n_dummies = _close_boundaries(canonical[fast], n_vertices)
    n = n_vertices + n_dummies
    label = _component_labels(closed[:, [0, 1]].ravel(), closed[:, [1, 2]].ravel(), n)
    face_label = label[closed[:, 0]]
    comp_faces = np.bincount(face_label, minlength=n)
    real_label = face_label[:len(fast)]
    firsts = np.sort(unique(real_label).first)
    comps = real_label[firsts]
    # Half-edges tail -> head of face f, with its third vertex, grouped by tail, sorted by head.
    tail, head = closed.ravel(), np.roll(closed, -1, axis=1).ravel()
    sort = np.argsort(tail * n + head, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(tail, minlength=n), out=indptr[1:])
    symbols, visit, refs, coded = _encode_components(
        closed, indptr, head[sort], np.roll(closed, -2, axis=1).ravel()[sort], sort // 3,
        np.bincount(closed.ravel(), minlength=n), n_vertices, firsts, comp_faces[comps], budget)
    fallback = np.ones(len(canonical), dtype=bool)
    fallback[fast] = False
    fallback[fast[isin(real_label, comps[~coded])]] = True
    return symbols, visit, refs, np.flatnonzero(fallback)


def _eg_decisions(values: np.ndarray) -> int:
    """An upper bound on the decisions of the (signed) exp-Golomb codes of ``values``."""
    return int((2 * np.frexp(np.abs(values).astype(np.float64) + 1)[1] + 2).sum())


def encode_connectivity(faces: np.ndarray, n_vertices: int,
                        keep_face_order: bool) -> tuple[bytes, Connectivity]:
    """Code ``faces`` over ``n_vertices`` vertices; returns the payload and what
    ``decode_connectivity`` will return for it."""
    n_vertices = int(n_vertices)
    faces = _as_faces(faces, n_vertices)
    n_faces = len(faces)
    canonical, position = canonical_faces(faces)
    symbols, visit, refs, fallback_ids = _traverse(canonical, n_vertices, _walk_budget(n_vertices, n_faces))

    reached = np.zeros(n_vertices, dtype=bool)
    reached[visit] = True
    order = np.concatenate([visit, np.flatnonzero(~reached)]).astype(np.int64)
    rank_of = np.empty(n_vertices, dtype=np.int64)
    rank_of[order] = np.arange(n_vertices)
    vertex_deltas = visit - _delta_bases(visit, refs)
    nbits = _bits_for(n_vertices)
    vertex_delta = _delta_is_cheaper(vertex_deltas, nbits)
    fallback = np.ascontiguousarray(rank_of[canonical[fallback_ids]].ravel())
    # Upper bounds on the coded decisions of the traversal, permutation, fallback, face order.
    decisions = [5 * symbols.size + _eg_decisions(symbols[:, 2:]) + 1,
                 _eg_decisions(vertex_deltas) if vertex_delta else len(visit) * nbits,
                 fallback.size * nbits, 0]
    if keep_face_order:
        rotation = _face_rotations(faces, canonical[position])
        face_deltas = np.diff(position, prepend=-1) - 1
        fbits = _bits_for(n_faces)
        face_delta = _delta_is_cheaper(face_deltas, fbits)
        decisions[3] = 2 * n_faces + (_eg_decisions(face_deltas) if face_delta else n_faces * fbits)
    flags = ((FLAG_KEEP_FACE_ORDER if keep_face_order else 0)
             | (FLAG_PERMUTATION_DELTA if vertex_delta else 0)
             | (FLAG_FACE_ORDER_DELTA if keep_face_order and face_delta else 0))

    enc = BitEncoder(sum(decisions))
    probs = _new_probs()
    _write_traversal(enc.state, enc.buffer(decisions[0]), probs, symbols)
    if vertex_delta:
        _write_signed(enc.state, enc.buffer(decisions[1]), probs, P_VD_MAG, P_VD_SIGN, vertex_deltas)
    else:
        _write_direct(enc.state, enc.buffer(decisions[1]), visit, nbits)
    _write_direct(enc.state, enc.buffer(decisions[2]), fallback, nbits)
    if keep_face_order:
        _write_face_order(enc.state, enc.buffer(decisions[3]), probs, position, face_deltas, rotation,
                          face_delta, fbits)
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


