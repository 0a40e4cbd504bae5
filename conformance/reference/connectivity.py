"""The connectivity payload, spec section 5."""

from .errors import ReferenceDecodeError, corrupt
from .rangecoder import Probs, RangeDecoder

KEEP_FACE_ORDER = 0x01
PERMUTATION_DELTA = 0x02
FACE_ORDER_DELTA = 0x04

ADD, DUMMY, SPLIT, MERGE = "ADD", "DUMMY", "SPLIT", "MERGE"


def bitlength(x: int) -> int:
    """Section 5.1: number of binary digits of ``x`` (0 for 0)."""
    return x.bit_length()


class Tables:
    """Section 5.2: the probability tables, fresh for each payload."""

    def __init__(self) -> None:
        self.COMPONENT = Probs(1)
        self.OP = Probs(6)
        self.VALENCE = Probs(48)
        self.VALENCE_TAIL = Probs(32)
        self.DUMMY = Probs(32)
        self.OFFSET = Probs(32)
        self.DEPTH = Probs(32)
        self.FREE_A = Probs(32)
        self.VD_MAG = Probs(32)
        self.VD_SIGN = Probs(1)
        self.FD_MAG = Probs(32)
        self.FD_SIGN = Probs(1)
        self.ROT = Probs(2)


class Slot:
    """Section 5.3: one occurrence of a vertex on an active list."""

    __slots__ = ("vert", "prv", "nxt", "free", "alive")

    def __init__(self, vert: int, free: int) -> None:
        self.vert = vert
        self.prv = None
        self.nxt = None
        self.free = free
        self.alive = True


class ActiveList:
    """Section 5.3: a cycle of slots described by ``head`` and ``length``."""

    __slots__ = ("head", "length")

    def __init__(self, head, length: int) -> None:
        self.head = head
        self.length = length


class Traversal:
    """Sections 5.2 (symbol codes), 5.3 (state and procedures) and 5.4 (traversal)."""

    def __init__(self, rc: RangeDecoder, t: Tables, V: int, F: int) -> None:
        self.rc = rc
        self.t = t
        self.V = V
        self.F = F
        self.valence_context = 1
        self.cur = ActiveList(None, 0)
        self.stack = []          # of ActiveList; the top is the last element
        self.faces = []
        self.refs = []
        self.walked = 0
        self.budget = 8 * (V + F) + 65536
        self.R = 0
        self.D = 0

    # --- section 5.2: symbol codes -------------------------------------------------

    def EG(self, T: Probs) -> int:
        """Section 5.2, exp-Golomb ``EG(T)``."""
        n = 0
        while self.rc.bit(T, min(n, 31)) == 1:
            n = n + 1
            if n > 40:
                raise corrupt("exp-Golomb prefix longer than 40")
        return (1 << n) - 1 + self.rc.direct(n)

    def SIGNED(self, MAG: Probs, SIGN: Probs) -> int:
        """Section 5.2, ``SIGNED(MAG, SIGN)``."""
        m = self.EG(MAG)
        if m > 0 and self.rc.bit(SIGN, 0) == 1:
            return -m
        return m

    def VALENCE(self) -> int:
        """Section 5.2, ``VALENCE()`` with its state ``valence_context``."""
        base = 16 * self.valence_context
        node = 1
        for _ in range(4):
            node = 2 * node + self.rc.bit(self.t.VALENCE, base + node)
        v = node - 16
        if v == 15:
            v = v + self.EG(self.t.VALENCE_TAIL)
        valence = v + 2
        self.valence_context = 0 if valence < 6 else (1 if valence == 6 else 2)
        return valence

    def OP(self, ctx: int) -> str:
        """Section 5.2, ``OP(ctx)``."""
        if self.rc.bit(self.t.OP, 3 * ctx) == 0:
            return ADD
        if self.rc.bit(self.t.OP, 3 * ctx + 1) == 0:
            return DUMMY
        if self.rc.bit(self.t.OP, 3 * ctx + 2) == 0:
            return SPLIT
        return MERGE

    # --- section 5.3.1: procedures ---------------------------------------------------

    def USE(self, s: Slot) -> None:
        """Section 5.3.1, ``USE(s)``."""
        s.free = s.free - 1
        if s.free < 0:
            raise corrupt("slot free count below zero")

    def EMIT(self, a: Slot, b: Slot, c: Slot) -> None:
        """Section 5.3.1, ``EMIT(a, b, c)``."""
        if a.vert == b.vert or b.vert == c.vert or a.vert == c.vert:
            raise corrupt("traversal emits a face with a repeated vertex")
        self.faces.append((a.vert, b.vert, c.vert))

    def NEW_REAL(self, ref: int) -> int:
        """Section 5.3.1, ``NEW_REAL(ref)``."""
        if self.R >= self.V:
            raise corrupt("traversal visits more vertices than the mesh has")
        r = self.R
        self.refs.append(ref)
        self.R += 1
        return r

    def WALK(self, start: Slot, offset: int, n: int) -> Slot:
        """Section 5.3.1, ``WALK(start, offset, n)``."""
        back = n - offset
        self.walked = self.walked + min(offset, back)
        if self.walked > self.budget:
            raise ReferenceDecodeError("connectivity walk budget exceeded", "limit")
        s = start
        if offset <= back:
            for _ in range(offset):
                s = s.nxt
        else:
            for _ in range(back):
                s = s.prv
        return s

    def CLOSE_LIST(self, candidates, L: ActiveList) -> None:
        """Section 5.3.1, ``CLOSE_LIST(candidates, L)``."""
        queue = list(candidates)
        qi = 0
        while qi < len(queue) and L.length > 0:
            v = queue[qi]
            qi += 1
            if not v.alive or v.free != 0:
                continue
            p = v.prv
            n = v.nxt
            self.EMIT(v, p, n)
            v.alive = False
            if L.length == 3:
                if p.free != 0 or n.free != 0:
                    raise corrupt("closing a three-slot list with free edges left")
                p.alive = False
                n.alive = False
                L.length = 0
                return
            p.nxt = n
            n.prv = p
            L.length = L.length - 1
            if L.head is v:
                L.head = n
            self.USE(p)
            self.USE(n)
            queue.append(p)
            queue.append(n)

    def CLOSE(self, candidates) -> None:
        """Section 5.3.1, ``CLOSE(candidates)``: close, then settle."""
        self.CLOSE_LIST(candidates, self.cur)
        while self.cur.length == 0 and self.stack:
            self.cur = self.stack.pop()

    def JOIN(self, s: Slot, free_a: int):
        """Section 5.3.1, ``JOIN(s, free_a)``."""
        f = self.cur.head
        p = f.prv
        if not 0 <= free_a <= s.free - 2:
            raise corrupt("free_a out of range")
        self.EMIT(f, p, s)
        b = Slot(s.vert, s.free - 2 - free_a)
        s.free = free_a
        nb = s.nxt
        s.nxt = f
        f.prv = s
        b.prv = p
        b.nxt = nb
        p.nxt = b
        nb.prv = b
        self.USE(f)
        self.USE(p)
        return s, b

    # --- section 5.4: traversal -------------------------------------------------------

    def INSERT(self, x: int, valence: int) -> None:
        """Section 5.4, ``INSERT(x, valence)`` (ADD and DUMMY)."""
        f = self.cur.head
        p = f.prv
        self.faces.append((f.vert, p.vert, x))
        t = Slot(x, valence - 2)
        t.prv = p
        t.nxt = f
        p.nxt = t
        f.prv = t
        self.cur.length = self.cur.length + 1
        self.USE(f)
        self.USE(p)
        self.CLOSE([f, p, t])

    def SPLIT(self, offset: int, free_a: int) -> None:
        """Section 5.4, ``SPLIT(offset, free_a)``."""
        n = self.cur.length
        if not 2 <= offset <= n - 3:
            raise corrupt("SPLIT offset out of range")
        f = self.cur.head
        p = f.prv
        a, b = self.JOIN(self.WALK(f, offset, n), free_a)
        L2 = ActiveList(b, n - offset)
        self.CLOSE_LIST([b, p], L2)
        if L2.length > 0:
            self.stack.append(L2)
        self.cur.length = offset + 1
        self.CLOSE([f, a])

    def MERGE(self, depth: int, offset: int, free_a: int) -> None:
        """Section 5.4, ``MERGE(depth, offset, free_a)``."""
        if not 0 <= depth < len(self.stack):
            raise corrupt("MERGE depth out of range")
        L = self.stack.pop(len(self.stack) - 1 - depth)
        h, m = L.head, L.length
        if not 0 <= offset < m:
            raise corrupt("MERGE offset out of range")
        f = self.cur.head
        p = f.prv
        a, b = self.JOIN(self.WALK(h, offset, m), free_a)
        self.cur.length = self.cur.length + m + 1
        self.CLOSE([f, p, a, b])

    def run(self) -> None:
        """Section 5.4, the traversal loop."""
        t = self.t
        F = self.F
        while self.rc.bit(t.COMPONENT, 0) == 1:
            if len(self.faces) >= 4 * F:
                raise corrupt("traversal emits too many faces")
            d0 = self.VALENCE()
            d1 = self.VALENCE()
            d2 = self.VALENCE()
            a = self.NEW_REAL(-1)
            b = self.NEW_REAL(a)
            c = self.NEW_REAL(a)
            s0, s1, s2 = Slot(a, d0 - 2), Slot(b, d1 - 2), Slot(c, d2 - 2)
            s0.nxt, s1.nxt, s2.nxt = s1, s2, s0
            s0.prv, s1.prv, s2.prv = s2, s0, s1
            self.faces.append((a, b, c))
            self.cur = ActiveList(s0, 3)
            self.CLOSE([s0, s1, s2])
            while self.cur.length > 0:
                f = self.cur.head
                p = f.prv
                ctx = 0 if f.free == 1 else 1
                op = self.OP(ctx)
                if op == ADD:
                    x = self.NEW_REAL(p.vert if p.vert >= 0 else f.vert)
                    self.INSERT(x, self.VALENCE())
                elif op == DUMMY:
                    self.D = self.D + 1
                    if self.D > F:
                        raise corrupt("more dummy vertices than faces")
                    self.INSERT(-self.D, self.EG(t.DUMMY) + 3)
                elif op == SPLIT:
                    offset = self.EG(t.OFFSET) + 2
                    self.SPLIT(offset, self.EG(t.FREE_A))
                else:
                    depth = self.EG(t.DEPTH)
                    offset = self.EG(t.OFFSET)
                    self.MERGE(depth, offset, self.EG(t.FREE_A))
                if len(self.faces) > 4 * F:
                    raise corrupt("traversal emits too many faces")


def read_permutation(tr: Traversal, delta: bool) -> list:
    """Section 5.5: the original indices of the ``R`` visited vertices, then ``order``."""
    V = tr.V
    wV = bitlength(V - 1) if V > 0 else 0
    used = [False] * V
    orig = [0] * tr.R
    for r in range(tr.R):
        if delta:
            if tr.refs[r] >= 0:
                base = orig[tr.refs[r]]
            elif r > 0:
                base = orig[r - 1]
            else:
                base = 0
            v = base + tr.SIGNED(tr.t.VD_MAG, tr.t.VD_SIGN)
        else:
            v = tr.rc.direct(wV)
        if not 0 <= v < V or used[v]:
            raise corrupt("permutation index out of range or repeated")
        orig[r] = v
        used[v] = True
    return orig + [v for v in range(V) if not used[v]]


def read_fallback(tr: Traversal, K: int) -> list:
    """Section 5.6: ``K`` fallback faces as ranks."""
    V = tr.V
    if K > 0 and V == 0:
        raise corrupt("fallback faces without vertices")
    wV = bitlength(V - 1) if V > 0 else 0
    out = []
    for _ in range(K):
        face = (tr.rc.direct(wV), tr.rc.direct(wV), tr.rc.direct(wV))
        if max(face) >= V:
            raise corrupt("fallback rank out of range")
        out.append(face)
    return out


def canonical_faces(faces: list) -> list:
    """Section 5.7, the canonical face list ``C``: rotate each face to its smallest
    rotation, then sort."""
    rotated = [min((a, b, c), (b, c, a), (c, a, b)) for (a, b, c) in faces]
    return sorted(rotated)


def read_face_order(tr: Traversal, C: list, delta: bool) -> list:
    """Section 5.7, the face-order block (``KEEP_FACE_ORDER``)."""
    F = tr.F
    wF = bitlength(F - 1) if F > 0 else 0
    out = [None] * F
    seen = [False] * F
    prev = -1
    for i in range(F):
        if delta:
            pos = prev + 1 + tr.SIGNED(tr.t.FD_MAG, tr.t.FD_SIGN)
        else:
            pos = tr.rc.direct(wF)
        if not 0 <= pos < F:
            raise corrupt("face position out of range")
        if seen[pos]:
            raise corrupt("face position repeated")
        seen[pos] = True
        k = 0 if tr.rc.bit(tr.t.ROT, 0) == 0 else 1 + tr.rc.bit(tr.t.ROT, 1)   # ROTATION()
        c = C[pos]
        out[i] = (c[k], c[(k + 1) % 3], c[(k + 2) % 3])
        prev = pos
    return out


def decode_connectivity(payload: bytes, V: int, F: int):
    """Section 5 (layout 5.1): returns ``(faces, order)``, faces in index numbering and
    output order, ``order[rank]`` = index."""
    if len(payload) < 1:
        raise corrupt("connectivity payload is empty")
    flags = payload[0]
    if flags & 0xF8:
        raise corrupt("connectivity flags have a reserved bit set")
    if flags & FACE_ORDER_DELTA and not flags & KEEP_FACE_ORDER:
        raise corrupt("FACE_ORDER_DELTA without KEEP_FACE_ORDER")
    if len(payload) < 5:
        raise corrupt("connectivity range-coded data shorter than 4 bytes")
    rc = RangeDecoder(payload[1:])
    tr = Traversal(rc, Tables(), V, F)
    tr.run()
    T = [fc for fc in tr.faces if fc[0] >= 0 and fc[1] >= 0 and fc[2] >= 0]
    if len(T) > F:
        raise corrupt("traversal yields more faces than the mesh has")
    order = read_permutation(tr, bool(flags & PERMUTATION_DELTA))
    fallback = read_fallback(tr, F - len(T))
    all_faces = [(order[a], order[b], order[c]) for (a, b, c) in T + fallback]
    C = canonical_faces(all_faces)
    if flags & KEEP_FACE_ORDER:
        faces = read_face_order(tr, C, bool(flags & FACE_ORDER_DELTA))
    else:
        faces = C
    return faces, order
