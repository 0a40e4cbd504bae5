"""Connectivity coding (spec section "Connectivity"): Touma–Gotsman valence coding of
the manifold, consistently oriented part of the mesh, plus a plain fallback for the rest.

The traversal grows a decoded region from a start triangle.  Its boundary is a stack of
cyclic *active lists* of vertex slots, each slot knowing how many of its vertex's edges
are still undecoded ("free").  The focus (head of the current list) conquers the face
across the edge from its predecessor: a new vertex with its valence (ADD, or DUMMY for
the dummy vertex that closes a boundary loop), or a vertex already on a list (SPLIT
of the current list, MERGE with a stacked one).  A slot whose free count reaches zero
closes its last face.  One state machine (``_start``, ``_add``, ``_split``, ``_merge``
over the arrays of ``_new_traversal``) is driven by the encoder (from the mesh) and by
the decoder (from the stream), so both stay in step.

Faces that valence coding cannot carry (degenerate, duplicate, on non-manifold or
inconsistently oriented edges, extra fans at non-manifold vertices) go to the fallback
list as fixed-width vertex ranks.  Vertices the traversal never reaches are appended
to the coding order in increasing original index.  The original vertex numbering and,
on request, the exact input face order are sent after the traversal.

This module is what a decoder needs (and the encoder shares): the canonical face list,
the traversal state machine, the symbol codes, the decoder.  The encoder's choices (the
fast path, extra fans, boundary dummies, walk order, delta or fixed-width coding) and
its kernels live in ``connectivity_encoder``.

The traversal and every per-symbol loop run as numba kernels that code bits inline on
the range coder's state arrays.  Kernels report failures as negative status codes
(``E_*``), which the Python side turns into exceptions; every kernel loop is bounded
and every index a stream can influence is checked before use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import CorruptStreamError, LimitExceededError
from .kernels import njit
from .rangecoder import (D_ERROR, BitDecoder, bit_length, decode_bit, decode_direct,
                         encode_bit, encode_direct, new_probs)

FLAG_KEEP_FACE_ORDER = 0x01
FLAG_PERMUTATION_DELTA = 0x02
FLAG_FACE_ORDER_DELTA = 0x04
_KNOWN_FLAGS = FLAG_KEEP_FACE_ORDER | FLAG_PERMUTATION_DELTA | FLAG_FACE_ORDER_DELTA

OP_ADD, OP_DUMMY, OP_SPLIT, OP_MERGE = 0, 1, 2, 3
#: Kind of the symbol row of a component's start triangle (the other rows carry an OP_*).
START = 4

VALENCE_CONTEXTS = 3      # context of a valence: the valence of the previous ADD (<6, 6, >6)
VALENCE_TREE_BITS = 4     # valence-2 in 0..14 by a bit tree, 15 escapes to an exp-Golomb tail
VALENCE_ESCAPE = (1 << VALENCE_TREE_BITS) - 1
OP_CONTEXTS = 2           # context of the op type: focus has one free edge left, or more
EG_CONTEXTS = 32          # unary-prefix probabilities of one exp-Golomb table
EG_MAX_PREFIX = 40        # longer prefixes are corrupt

# Offsets of the spec's probability tables in one flat array (section 5.2).
P_COMPONENT = 0
P_OP = P_COMPONENT + 1
P_VALENCE = P_OP + 3 * OP_CONTEXTS
P_VALENCE_TAIL = P_VALENCE + (VALENCE_CONTEXTS << VALENCE_TREE_BITS)
P_DUMMY = P_VALENCE_TAIL + EG_CONTEXTS
P_OFFSET = P_DUMMY + EG_CONTEXTS
P_DEPTH = P_OFFSET + EG_CONTEXTS
P_FREE_A = P_DEPTH + EG_CONTEXTS
P_VD_MAG = P_FREE_A + EG_CONTEXTS
P_VD_SIGN = P_VD_MAG + EG_CONTEXTS
P_FD_MAG = P_VD_SIGN + 1
P_FD_SIGN = P_FD_MAG + EG_CONTEXTS
P_ROT = P_FD_SIGN + 1
N_PROBS = P_ROT + 2

# Kernel status codes (0 = success).
E_OVERRUN, E_EG_PREFIX, E_DEGENERATE, E_EXHAUSTED, E_CLOSED_FREE = -1, -2, -3, -4, -5
E_SPLIT_OFFSET, E_MERGE_DEPTH, E_MERGE_OFFSET, E_FREE_A, E_WALK_BUDGET = -6, -7, -8, -9, -10
E_VERTICES, E_FACES, E_DUMMIES, E_PERMUTATION, E_FACE_POSITION, E_CAPACITY = -11, -12, -13, -14, -15, -16

_ERRORS = {
    E_OVERRUN: "range-coded data ended before all its symbols were decoded",
    E_EG_PREFIX: "connectivity exp-Golomb prefix too long",
    E_DEGENERATE: "connectivity traversal produced a degenerate face",
    E_EXHAUSTED: "connectivity valence exhausted (negative free count)",
    E_CLOSED_FREE: "connectivity triangle closed with free edges left",
    E_SPLIT_OFFSET: "connectivity SPLIT offset out of range",
    E_MERGE_DEPTH: "connectivity MERGE refers to a list not on the stack",
    E_MERGE_OFFSET: "connectivity MERGE offset out of range",
    E_FREE_A: "connectivity SPLIT/MERGE free count out of range",
    E_VERTICES: "connectivity traversal visits more vertices than the mesh has",
    E_FACES: "connectivity traversal produces more faces than the mesh has",
    E_DUMMIES: "connectivity traversal has more boundary loops than faces",
    E_PERMUTATION: "connectivity vertex permutation is not a permutation",
    E_FACE_POSITION: "connectivity face position beyond the face count",
    E_CAPACITY: "connectivity traversal outgrew its proven bounds",
}


def _raise_for(status: int) -> None:
    """Raise the exception of a kernel's status code (nothing for 0)."""
    if status == E_WALK_BUDGET:
        raise LimitExceededError("connectivity SPLIT/MERGE offsets exceed the decoder's walk budget")
    if status:
        raise CorruptStreamError(_ERRORS[status])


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


def canonical_faces(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


# --------------------------------------------------------------------------- traversal state

# Slot fields, rows of the traversal's ``slots`` array.
S_VERT, S_PRV, S_NXT, S_FREE, S_ALIVE = 0, 1, 2, 3, 4
# Scalars of the traversal's ``st`` array: slots in use, current list, walk, faces, stack.
T_SLOTS, T_HEAD, T_LENGTH, T_WALKED, T_BUDGET, T_FACES, T_STACK = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True)
def _new_traversal(capacity, budget):
    """The decoder's traversal state (normative behaviour), shared with the encoder, for
    at most ``capacity`` iterations (a start or an operation each): ``(slots, faces,
    stack, queue, st)``.  ``faces`` holds the emitted triangles as vertex ids, ``stack``
    the ``(head, length)`` pairs of the stacked lists; running out of room is E_CAPACITY."""
    slots = np.empty((5, 3 * capacity + 3), np.int64)
    faces = np.empty((4 * capacity + 4, 3), np.int64)
    stack = np.empty((capacity + 1, 2), np.int64)
    queue = np.empty(6 * capacity + 16, np.int64)
    t = slots, faces, stack, queue, np.empty(7, np.int64)
    _reset(t, budget)
    return t


@njit(cache=True)
def _reset(t, budget):
    """Empty the traversal (no slots, faces, lists) with a fresh walk ``budget``."""
    st = t[4]
    st[:] = 0
    st[T_HEAD] = -1
    st[T_BUDGET] = budget


@njit(cache=True)
def _slot(t, vertex, free):
    slots, _, _, _, st = t
    s = st[T_SLOTS]
    if s >= slots.shape[1]:
        return E_CAPACITY
    st[T_SLOTS] = s + 1
    slots[S_VERT, s] = vertex
    slots[S_PRV, s] = s
    slots[S_NXT, s] = s
    slots[S_FREE, s] = free
    slots[S_ALIVE, s] = 1
    return s


@njit(cache=True)
def _append_face(t, va, vb, vc):
    faces, st = t[1], t[4]
    k = st[T_FACES]
    if k >= faces.shape[0]:
        return E_CAPACITY
    faces[k, 0] = va
    faces[k, 1] = vb
    faces[k, 2] = vc
    st[T_FACES] = k + 1
    return 0


@njit(cache=True)
def _emit(t, a, b, c):
    """EMIT: the face of slots a, b, c; E_DEGENERATE if two share a vertex."""
    slots = t[0]
    va, vb, vc = slots[S_VERT, a], slots[S_VERT, b], slots[S_VERT, c]
    if va == vb or vb == vc or va == vc:
        return E_DEGENERATE
    return _append_face(t, va, vb, vc)


@njit(cache=True)
def _use(t, s):
    slots = t[0]
    slots[S_FREE, s] -= 1
    return E_EXHAUSTED if slots[S_FREE, s] < 0 else 0


@njit(cache=True)
def _close_list(t, candidates, head, length):
    """CLOSE_LIST on the list ``(head, length)``: returns ``(status, head, length)``."""
    slots, _, _, queue, _ = t
    tail = 0
    for c in candidates:
        queue[tail] = c
        tail += 1
    at = 0
    while at < tail and length:
        v = queue[at]
        at += 1
        if not slots[S_ALIVE, v] or slots[S_FREE, v]:
            continue
        p, n = slots[S_PRV, v], slots[S_NXT, v]
        err = _emit(t, v, p, n)
        if err:
            return err, head, length
        slots[S_ALIVE, v] = 0
        if length == 3:
            if slots[S_FREE, p] or slots[S_FREE, n]:
                return E_CLOSED_FREE, head, length
            slots[S_ALIVE, p] = 0
            slots[S_ALIVE, n] = 0
            return 0, -1, 0
        slots[S_NXT, p] = n
        slots[S_PRV, n] = p
        length -= 1
        if head == v:
            head = n
        err = _use(t, p)
        if err:
            return err, head, length
        err = _use(t, n)
        if err:
            return err, head, length
        if tail + 2 > queue.shape[0]:
            return E_CAPACITY, head, length
        queue[tail] = p
        queue[tail + 1] = n
        tail += 2
    return 0, head, length


@njit(cache=True)
def _close(t, candidates):
    """CLOSE: close the current list's full slots, then settle on the next list."""
    stack, st = t[2], t[4]
    err, head, length = _close_list(t, candidates, st[T_HEAD], st[T_LENGTH])
    while not length and st[T_STACK]:
        st[T_STACK] -= 1
        head, length = stack[st[T_STACK], 0], stack[st[T_STACK], 1]
    st[T_HEAD] = head
    st[T_LENGTH] = length
    return err


@njit(cache=True)
def _start(t, v0, v1, v2, d0, d1, d2):
    """The start triangle of a new component, with valences d0, d1, d2."""
    slots, st = t[0], t[4]
    s0 = _slot(t, v0, d0 - 2)
    s1 = _slot(t, v1, d1 - 2)
    s2 = _slot(t, v2, d2 - 2)
    if s0 < 0 or s1 < 0 or s2 < 0:
        return E_CAPACITY
    slots[S_NXT, s0], slots[S_PRV, s1] = s1, s0
    slots[S_NXT, s1], slots[S_PRV, s2] = s2, s1
    slots[S_NXT, s2], slots[S_PRV, s0] = s0, s2
    err = _append_face(t, v0, v1, v2)
    if err:
        return err
    st[T_HEAD] = s0
    st[T_LENGTH] = 3
    return _close(t, (s0, s1, s2))


@njit(cache=True)
def _add(t, vertex, valence):
    """ADD/DUMMY (INSERT): the face (focus, predecessor, new vertex)."""
    slots, st = t[0], t[4]
    f = st[T_HEAD]
    p = slots[S_PRV, f]
    x = _slot(t, vertex, valence - 2)
    if x < 0:
        return x
    slots[S_PRV, x], slots[S_NXT, x] = p, f
    slots[S_NXT, p] = x
    slots[S_PRV, f] = x
    err = _append_face(t, slots[S_VERT, f], slots[S_VERT, p], vertex)
    if err:
        return err
    st[T_LENGTH] += 1
    err = _use(t, f)
    if err:
        return err
    err = _use(t, p)
    if err:
        return err
    return _close(t, (f, p, x))


@njit(cache=True)
def _walk(t, start, offset, length):
    """WALK: the slot ``offset`` steps after ``start`` on a list of ``length``, or E_WALK_BUDGET."""
    slots, st = t[0], t[4]
    back = length - offset
    st[T_WALKED] += min(offset, back)
    if st[T_WALKED] > st[T_BUDGET]:
        return E_WALK_BUDGET
    s = start
    if offset <= back:
        for _ in range(offset):
            s = slots[S_NXT, s]
    else:
        for _ in range(back):
            s = slots[S_PRV, s]
    return s


@njit(cache=True)
def _join(t, s, free_a):
    """JOIN: the face (focus, predecessor, slot s's vertex), splitting s into s (A) and a
    new slot B; returns ``(status, B)``."""
    slots, st = t[0], t[4]
    f = st[T_HEAD]
    p = slots[S_PRV, f]
    if not 0 <= free_a <= slots[S_FREE, s] - 2:
        return E_FREE_A, -1
    err = _emit(t, f, p, s)
    if err:
        return err, -1
    b = _slot(t, slots[S_VERT, s], slots[S_FREE, s] - 2 - free_a)
    if b < 0:
        return b, -1
    slots[S_FREE, s] = free_a
    nb = slots[S_NXT, s]
    slots[S_NXT, s], slots[S_PRV, f] = f, s
    slots[S_PRV, b], slots[S_NXT, b] = p, nb
    slots[S_NXT, p], slots[S_PRV, nb] = b, b
    err = _use(t, f)
    if err:
        return err, -1
    return _use(t, p), b


@njit(cache=True)
def _walk_and_join(t, start, offset, length, free_a):
    """WALK from ``start`` then JOIN the slot reached: ``(status, A, B)``."""
    a = _walk(t, start, offset, length)
    if a < 0:
        return a, -1, -1
    err, b = _join(t, a, free_a)
    return err, a, b


@njit(cache=True)
def _split(t, offset, free_a):
    """SPLIT: join the focus to the slot ``offset`` steps after it in the current list."""
    slots, _, stack, _, st = t
    n = st[T_LENGTH]
    if not 2 <= offset <= n - 3:
        return E_SPLIT_OFFSET
    f = st[T_HEAD]
    p = slots[S_PRV, f]
    err, a, b = _walk_and_join(t, f, offset, n, free_a)
    if err:
        return err
    err, rest_head, rest_length = _close_list(t, (b, p), b, n - offset)
    if err:
        return err
    if rest_length:
        k = st[T_STACK]
        if k >= stack.shape[0]:
            return E_CAPACITY
        stack[k, 0], stack[k, 1] = rest_head, rest_length
        st[T_STACK] = k + 1
    st[T_LENGTH] = offset + 1
    return _close(t, (f, a))


@njit(cache=True)
def _merge(t, depth, offset, free_a):
    """MERGE: join the focus to a slot of the stacked list ``depth`` below the top."""
    slots, _, stack, _, st = t
    k = st[T_STACK]
    if not 0 <= depth < k:
        return E_MERGE_DEPTH
    i = k - 1 - depth
    other_head, other_length = stack[i, 0], stack[i, 1]
    for j in range(i, k - 1):
        stack[j, 0], stack[j, 1] = stack[j + 1, 0], stack[j + 1, 1]
    st[T_STACK] = k - 1
    if not 0 <= offset < other_length:
        return E_MERGE_OFFSET
    f = st[T_HEAD]
    p = slots[S_PRV, f]
    err, a, b = _walk_and_join(t, other_head, offset, other_length, free_a)
    if err:
        return err
    st[T_LENGTH] += other_length + 1
    return _close(t, (f, p, a, b))


# --------------------------------------------------------------------------- symbol codes

def _new_probs() -> np.ndarray:
    """All probability tables of one payload, fresh (offsets P_*)."""
    return new_probs(N_PROBS)


@njit(cache=True)
def _put_eg(state, out, probs, table, value):
    """Exp-Golomb code of ``value >= 0``: adaptive unary prefix n, then n direct bits."""
    n = bit_length(value + 1) - 1
    for i in range(n):
        encode_bit(state, out, probs, table + min(i, EG_CONTEXTS - 1), 1)
    encode_bit(state, out, probs, table + min(n, EG_CONTEXTS - 1), 0)
    encode_direct(state, out, value + 1 - (1 << n), n)


@njit(cache=True)
def _get_eg(state, data, probs, table):
    """Inverse of ``_put_eg``, or a status: E_OVERRUN if the data ran out (checked first),
    E_EG_PREFIX for a prefix longer than EG_MAX_PREFIX."""
    n = 0
    while decode_bit(state, data, probs, table + min(n, EG_CONTEXTS - 1)):
        n += 1
        if n > EG_MAX_PREFIX:
            return E_OVERRUN if state[D_ERROR] else E_EG_PREFIX
    value = (1 << n) - 1 + decode_direct(state, data, n)
    return E_OVERRUN if state[D_ERROR] else value


@njit(cache=True)
def _put_signed(state, out, probs, table, sign, value):
    """Exp-Golomb magnitude, then (if non-zero) an adaptive sign bit, 1 = negative."""
    _put_eg(state, out, probs, table, abs(value))
    if value:
        encode_bit(state, out, probs, sign, 1 if value < 0 else 0)


@njit(cache=True)
def _get_signed(state, data, probs, table, sign):
    """``(value, status)``: the inverse of ``_put_signed``."""
    magnitude = _get_eg(state, data, probs, table)
    if magnitude < 0:
        return 0, magnitude
    if magnitude and decode_bit(state, data, probs, sign):
        magnitude = -magnitude
    return magnitude, E_OVERRUN if state[D_ERROR] else 0


@njit(cache=True)
def _valence_context(valence):
    return 0 if valence < 6 else (1 if valence == 6 else 2)


@njit(cache=True)
def _put_valence(state, out, probs, context, valence):
    """Code ``valence`` in ``context``; returns the next valence context."""
    value = valence - 2
    base = P_VALENCE + (context << VALENCE_TREE_BITS)
    leaf = min(value, VALENCE_ESCAPE)
    node = 1
    for i in range(VALENCE_TREE_BITS - 1, -1, -1):
        bit = (leaf >> i) & 1
        encode_bit(state, out, probs, base + node, bit)
        node = 2 * node + bit
    if leaf == VALENCE_ESCAPE:
        _put_eg(state, out, probs, P_VALENCE_TAIL, value - VALENCE_ESCAPE)
    return _valence_context(valence)


@njit(cache=True)
def _get_valence(state, data, probs, context):
    """``(valence or status, next context)``."""
    base = P_VALENCE + (context << VALENCE_TREE_BITS)
    node = 1
    for _ in range(VALENCE_TREE_BITS):
        node = 2 * node + decode_bit(state, data, probs, base + node)
    value = node - (1 << VALENCE_TREE_BITS)
    if value == VALENCE_ESCAPE:
        tail = _get_eg(state, data, probs, P_VALENCE_TAIL)
        if tail < 0:
            return tail, context
        value += tail
    if state[D_ERROR]:
        return E_OVERRUN, context
    return value + 2, _valence_context(value + 2)


@njit(cache=True)
def _put_op(state, out, probs, context, op):
    base = P_OP + 3 * context
    encode_bit(state, out, probs, base, 1 if op != OP_ADD else 0)
    if op != OP_ADD:
        encode_bit(state, out, probs, base + 1, 1 if op != OP_DUMMY else 0)
        if op != OP_DUMMY:
            encode_bit(state, out, probs, base + 2, 1 if op == OP_MERGE else 0)


@njit(cache=True)
def _get_op(state, data, probs, context):
    base = P_OP + 3 * context
    if not decode_bit(state, data, probs, base):
        return OP_ADD
    if not decode_bit(state, data, probs, base + 1):
        return OP_DUMMY
    return OP_MERGE if decode_bit(state, data, probs, base + 2) else OP_SPLIT


# --------------------------------------------------------------------------- decoder kernels

@njit(cache=True)
def _get_operands(state, data, probs, tables, out):
    """One exp-Golomb operand per table into ``out``; 0, or the first one's error status."""
    for k in range(len(tables)):
        out[k] = _get_eg(state, data, probs, tables[k])
        if out[k] < 0:
            return out[k]
    return 0


@njit(cache=True)
def _decode_traversal_kernel(state, data, probs, n_vertices, n_faces, budget, capacity):
    """Section 5.4 for at most ``capacity`` iterations: ``(status, faces, refs)``.

    ``faces`` are the emitted triangles (ranks, dummies as -1, -2, ...), ``refs`` the
    permutation reference of each real vertex."""
    t = _new_traversal(capacity, budget)
    slots, faces, _, _, st = t
    refs = np.empty(min(n_vertices, 3 * capacity), np.int64)
    operands = np.zeros(3, np.int64)   # three start valences; an operation's operands
    n_refs = n_iterations = n_dummies = 0
    face_limit = 4 * n_faces
    context = 1
    status = 0
    while status == 0:
        more = decode_bit(state, data, probs, P_COMPONENT)
        if state[D_ERROR]:
            status = E_OVERRUN
            break
        if not more:
            break
        if st[T_FACES] >= face_limit:
            status = E_FACES
            break
        if n_iterations >= capacity:
            status = E_CAPACITY
            break
        n_iterations += 1
        for k in range(3):
            operands[k], context = _get_valence(state, data, probs, context)
            if operands[k] < 0:
                status = operands[k]
                break
        if status:
            break
        if n_refs + 3 > n_vertices:
            status = E_VERTICES
            break
        if n_refs + 3 > len(refs):
            status = E_CAPACITY
            break
        a = n_refs
        refs[a], refs[a + 1], refs[a + 2] = -1, a, a
        n_refs += 3
        status = _start(t, a, a + 1, a + 2, operands[0], operands[1], operands[2])
        while status == 0 and st[T_LENGTH]:
            f = st[T_HEAD]
            ctx = 0 if slots[S_FREE, f] == 1 else 1
            op = _get_op(state, data, probs, ctx)
            if state[D_ERROR]:
                status = E_OVERRUN
                break
            if n_iterations >= capacity:
                status = E_CAPACITY
                break
            n_iterations += 1
            if op == OP_ADD:
                if n_refs >= n_vertices:
                    status = E_VERTICES
                    break
                if n_refs >= len(refs):
                    status = E_CAPACITY
                    break
                vf, vp = slots[S_VERT, f], slots[S_VERT, slots[S_PRV, f]]
                refs[n_refs] = vp if vp >= 0 else vf
                n_refs += 1
                valence, context = _get_valence(state, data, probs, context)
                if valence < 0:
                    status = valence
                    break
                status = _add(t, n_refs - 1, valence)
            elif op == OP_DUMMY:
                n_dummies += 1
                if n_dummies > n_faces:
                    status = E_DUMMIES
                    break
                status = _get_operands(state, data, probs, (P_DUMMY,), operands)
                if status:
                    break
                status = _add(t, -n_dummies, operands[0] + 3)
            elif op == OP_SPLIT:
                status = _get_operands(state, data, probs, (P_OFFSET, P_FREE_A), operands)
                if status:
                    break
                status = _split(t, operands[0] + 2, operands[1])
            else:
                status = _get_operands(state, data, probs, (P_DEPTH, P_OFFSET, P_FREE_A), operands)
                if status:
                    break
                status = _merge(t, operands[0], operands[1], operands[2])
            if status == 0 and st[T_FACES] > face_limit:
                status = E_FACES
    return status, faces[:st[T_FACES]], refs[:n_refs]


@njit(cache=True)
def _read_permutation(state, data, probs, refs, n_vertices, delta, nbits):
    """Section 5.5: ``(status, visit, used)``: ``visit[r]`` the input vertex of rank ``r``
    for the visited ranks, whose references ``refs`` give each delta's base (``refs[r] <
    r`` by construction), and ``used[v]`` whether input vertex ``v`` was assigned."""
    visit = np.empty(len(refs), np.int64)
    used = np.zeros(n_vertices, np.bool_)
    for rank in range(len(refs)):
        if delta:
            ref = refs[rank]
            base = visit[ref] if ref >= 0 else (visit[rank - 1] if rank else 0)
            d, status = _get_signed(state, data, probs, P_VD_MAG, P_VD_SIGN)
            if status:
                return status, visit, used
            v = base + d
        else:
            v = decode_direct(state, data, nbits)
            if state[D_ERROR]:
                return E_OVERRUN, visit, used
        if not 0 <= v < n_vertices or used[v]:
            return E_PERMUTATION, visit, used
        used[v] = True
        visit[rank] = v
    return 0, visit, used


@njit(cache=True)
def _read_direct(state, data, count, nbits):
    """``count`` fixed-width fields, fewer if the data runs out first (see D_ERROR); the
    array grows as values arrive, so a claimed count costs no memory the data cannot fill."""
    values = np.empty(min(count, 1024), np.int64)
    for i in range(count):
        if i == len(values):
            grown = np.empty(min(count, 2 * i), np.int64)
            grown[:i] = values
            values = grown
        values[i] = decode_direct(state, data, nbits)
        if state[D_ERROR]:
            return values[:i + 1]
    return values


@njit(cache=True)
def _read_face_order(state, data, probs, n_faces, delta, fbits):
    """Section 5.7's face positions and rotations: ``(status, position, rotation)``."""
    position = np.empty(n_faces, np.int64)
    rotation = np.empty(n_faces, np.int64)
    previous = -1
    for i in range(n_faces):
        if delta:
            d, status = _get_signed(state, data, probs, P_FD_MAG, P_FD_SIGN)
            if status:
                return status, position, rotation
            previous += 1 + d
        else:
            previous = decode_direct(state, data, fbits)
            if state[D_ERROR]:
                return E_OVERRUN, position, rotation
        if not 0 <= previous < n_faces:
            return E_FACE_POSITION, position, rotation
        position[i] = previous
        k = decode_bit(state, data, probs, P_ROT)
        if k:
            k += decode_bit(state, data, probs, P_ROT + 1)
        if state[D_ERROR]:
            return E_OVERRUN, position, rotation
        rotation[i] = k
    return 0, position, rotation


# --------------------------------------------------------------------------- decoder

def _bits_for(count: int) -> int:
    """Width of a fixed-width field holding values ``0 .. count-1``."""
    return max(count - 1, 0).bit_length()


def _initial_capacity(n_vertices: int, n_faces: int, n_bytes: int) -> int:
    """Traversal iterations the decoder first makes room for (doubled while it runs out):
    enough for any stream our encoder writes, and never more than the data could hold."""
    return min(n_vertices + n_faces + 64, 256 * n_bytes + 64)


def _decode_traversal(dec: BitDecoder, probs: np.ndarray, n_vertices: int,
                      n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Section 5.4: the emitted faces (ranks; dummies -1, -2, ...) and each real vertex's
    permutation reference (see ``_decode_traversal_kernel``).

    A stream runs at most ``4 F + 1`` iterations; room for them is made step by step so
    that memory follows the stream rather than the face count it claims."""
    full = 4 * n_faces + 1
    capacity = min(full, _initial_capacity(n_vertices, n_faces, len(dec.data)))
    budget = _walk_budget(n_vertices, n_faces)
    state, initial_probs = dec.state.copy(), probs.copy()
    while True:
        status, faces, refs = _decode_traversal_kernel(
            dec.state, dec.data, probs, n_vertices, n_faces, budget, capacity)
        if status != E_CAPACITY or capacity == full:
            break
        capacity = min(full, 2 * capacity)
        dec.state[:] = state
        probs[:] = initial_probs
    _raise_for(status)
    return faces, refs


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
    probs = _new_probs()
    emitted, refs = _decode_traversal(dec, probs, n_vertices, n_faces)
    tg = emitted[np.all(emitted >= 0, axis=1)]
    if len(tg) > n_faces:
        raise CorruptStreamError("connectivity traversal produces more faces than the mesh has")
    nbits = _bits_for(n_vertices)
    status, visit, used = _read_permutation(dec.state, dec.data, probs, refs, n_vertices,
                                            bool(flags & FLAG_PERMUTATION_DELTA), nbits)
    _raise_for(status)
    order = np.concatenate([visit, np.flatnonzero(~used)]).astype(np.int64)
    n_fallback = n_faces - len(tg)
    if n_fallback and not n_vertices:
        raise CorruptStreamError("connectivity fallback faces in a mesh without vertices")
    fallback = _read_direct(dec.state, dec.data, 3 * n_fallback, nbits)
    dec.check()
    fallback = fallback.reshape(-1, 3)
    if fallback.size and fallback.max() >= n_vertices:
        raise CorruptStreamError("connectivity fallback face refers to a vertex beyond the mesh")
    canonical, _ = canonical_faces(order[np.concatenate([tg, fallback])])
    if flags & FLAG_KEEP_FACE_ORDER:
        status, position, rotation = _read_face_order(dec.state, dec.data, probs, n_faces,
                                                      bool(flags & FLAG_FACE_ORDER_DELTA), _bits_for(n_faces))
        _raise_for(status)
        if n_faces and np.bincount(position, minlength=n_faces).max() > 1:
            raise CorruptStreamError("connectivity face order is not a permutation")
        faces = canonical[position]
        faces = faces[np.arange(n_faces)[:, None], (np.arange(3)[None, :] + rotation[:, None]) % 3]
    else:
        faces = canonical
    dec.check()
    return Connectivity(order=order, faces=np.ascontiguousarray(faces, dtype=np.int64))
