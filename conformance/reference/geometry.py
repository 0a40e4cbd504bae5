"""Sections 6 (topology), 8 (residual coding), 9 (intra), 10 (inter frames) and 16
(adaptive residual coding)."""

from .errors import corrupt
from .rangecoder import Probs, RangeDecoder, TwoRateProbs

INTRA, INTER = "INTRA", "INTER"
ZERO, SIGN, PREFIX, MANTISSA = 0, 50, 155, 2555
TABLE_SIZE = 2699
# Section 16.4's table.
ZERO2, SIGN2, PREFIX2, MANTISSA2 = 0, 300, 825, 15225
TABLE_SIZE2 = 15369
MAX_MAG = 1 << 47
Q_LIMIT = 1 << 30


class Topology:
    """Section 6: edges, ``N(j)``, ``key(j)`` and ``P(j)`` over ranks."""

    def __init__(self, faces: list, order: list) -> None:
        V = len(order)
        rank = [0] * V
        for r, v in enumerate(order):
            rank[v] = r
        rfaces = [(rank[a], rank[b], rank[c]) for (a, b, c) in faces]
        # Edges: unordered pairs of distinct ranks over the three sides of each face.
        self.edges = set()
        for (f0, f1, f2) in rfaces:
            for a, b in ((f0, f1), (f1, f2), (f2, f0)):
                if a != b:
                    self.edges.add((min(a, b), max(a, b)))
        adj = [set() for _ in range(V)]
        for a, b in self.edges:
            adj[a].add(b)
            adj[b].add(a)
        # Neighbourhood N(j): earlier neighbours, ascending, at most the 8 largest.
        self.N = []
        for j in range(V):
            E = sorted(u for u in adj[j] if u < j)
            self.N.append(E[-8:] if len(E) > 8 else E)
        # Section 15.1 (1.2): the ring, all neighbours ascending, at most the 8 largest.
        self.ring = [sorted(adj[j])[-8:] for j in range(V)]
        # Pattern key.
        self.key = []
        for j in range(V):
            u = self.N[j]
            K = len(u)
            mask = 0
            p = 0
            for m in range(K):
                for n in range(m + 1, K):
                    if (u[m], u[n]) in self.edges:
                        mask |= 1 << p
                    p += 1
            self.key.append(K << 28 | mask)
        # Parallelogram candidates P(j).
        proper = [f for f in rfaces if len(set(f)) == 3]
        by_pair = {}
        for i, f in enumerate(proper):
            for a, b in ((f[0], f[1]), (f[1], f[2]), (f[0], f[2])):
                by_pair.setdefault((min(a, b), max(a, b)), []).append(i)
        self.P = [set() for _ in range(V)]
        for i, f in enumerate(proper):
            v = max(f)
            a, b = sorted(x for x in f if x != v)
            for gi in by_pair.get((a, b), []):
                if gi == i:
                    continue
                g = proper[gi]
                c = [x for x in g if x != a and x != b][0]
                if c < v:
                    self.P[v].add((a, b, c))


def sign(x: int) -> int:
    """Section 8: ``sign(x)``."""
    return (x > 0) - (x < 0)


def contexts(topo: Topology, j: int, axis: int, r: list, prev: list) -> tuple:
    """Section 8.2, ``contexts(j, axis)``."""
    N = topo.N[j]
    K = len(N)
    S = sum(abs(r[u][axis]) for u in N)
    T = sum(r[u][axis] for u in N)
    U = sum(prev[u][axis] for u in N)
    p = prev[j][axis]
    if K == 0:
        nb = 9
        sv = 0
    else:
        nb = min(((4 * S) // K).bit_length(), 8)
        sv = sign(T) * min(((2 * abs(T)) // K).bit_length(), 3)
    pb = min(abs(p).bit_length(), 4)
    m = nb * 5 + pb
    pv = sign(p) * min(abs(p), 2)
    sp = sign(U)
    lean = sign(sign(T) + sign(p))
    pc = min(pb, 2)
    return m, sv, pv, sp, lean, pc


def decode_component(rc: RangeDecoder, P: Probs, ctx: tuple) -> int:
    """Section 8.3, ``decode_component``."""
    m, sv, pv, sp, lean, pc = ctx
    if rc.bit(P, ZERO + m) == 0:
        return 0
    neg = rc.bit(P, SIGN + ((sv + 3) * 5 + pv + 2) * 3 + sp + 1)
    s = 1 - 2 * neg
    agree = s * lean + 1
    n = 1
    while rc.bit(P, PREFIX + (m * 3 + agree) * 16 + min(n - 1, 15)) == 1:
        n = n + 1
        if n > 48:
            raise corrupt("residual bit length above 48")
    return s * decode_mantissa(rc, P, MANTISSA, pc, n)


def decode_mantissa(rc: RangeDecoder, P, mantissa: int, pc: int, n: int) -> int:
    """Section 8.3, ``decode_component`` from ``mag = 1`` on: the magnitude of bit length
    ``n``, its MANTISSA part at offset ``mantissa`` (section 8.1, or 16.4)."""
    mag = 1
    if n >= 2:
        base = mantissa + (pc * 16 + min(n - 2, 15)) * 3
        b1 = rc.bit(P, base + 0)
        mag = 2 + b1
        if n >= 3:
            mag = 2 * mag + rc.bit(P, base + 1 + b1)
            mag = mag * (1 << (n - 3)) + rc.direct(n - 3)
    if mag > MAX_MAG:
        raise corrupt("residual magnitude above 2^47")
    return mag


def residuals(rc: RangeDecoder, tables: dict, kind: str, prev: list, topo: Topology) -> list:
    """Section 8.3, ``residuals(kind, prev)``."""
    P = tables[kind]
    V = len(topo.N)
    r = []
    for j in range(V):
        ctxs = [contexts(topo, j, axis, r, prev) for axis in range(3)]
        r.append(tuple(decode_component(rc, P, ctxs[axis]) for axis in range(3)))
    return r


def history_classes(H: list, G: list, j: int, axis: int) -> tuple:
    """Section 16.3: ``h`` and ``g`` of rank ``j``, axis ``axis``."""
    h = min((H[j][axis] >> 4).bit_length(), 5)
    g = sign(G[j][axis]) * min((abs(G[j][axis]) >> 4).bit_length(), 2)
    return h, g


def update_history(H: list, G: list, j: int, axis: int, v: int) -> None:
    """Section 16.3: the history update after the INTER component ``v``."""
    c = min(max(v, -64), 64)
    H[j][axis] = H[j][axis] - (H[j][axis] >> 2) + 16 * abs(c)
    G[j][axis] = G[j][axis] - (G[j][axis] >> 2) + 16 * c


def decode_component2(rc: RangeDecoder, P: TwoRateProbs, ctx: tuple, h: int, g: int) -> int:
    """Section 16.4, ``decode_component2``."""
    m, sv, pv, sp, lean, pc = ctx
    if rc.bit(P, ZERO2 + m * 6 + h) == 0:
        return 0
    neg = rc.bit(P, SIGN2 + (((sv + 3) * 5 + pv + 2) * 3 + sp + 1) * 5 + g + 2)
    s = 1 - 2 * neg
    agree = s * lean + 1
    n = 1
    while rc.bit(P, PREFIX2 + ((m * 6 + h) * 3 + agree) * 16 + min(n - 1, 15)) == 1:
        n = n + 1
        if n > 48:
            raise corrupt("residual bit length above 48")
    return s * decode_mantissa(rc, P, MANTISSA2, pc, n)


def residuals2(rc: RangeDecoder, tables: dict, kind: str, prev: list, topo: Topology, history: tuple) -> list:
    """Section 16.4, ``residuals2(kind, prev)``; ``history`` is ``(H, G)``, updated."""
    H, G = history
    P = tables[kind]
    V = len(topo.N)
    r = []
    for j in range(V):
        ctxs = [contexts(topo, j, axis, r, prev) for axis in range(3)]
        classes = [history_classes(H, G, j, axis) for axis in range(3)]
        rj = []
        for axis in range(3):
            v = decode_component2(rc, P, ctxs[axis], *classes[axis])
            if kind == INTER:
                update_history(H, G, j, axis, v)
            rj.append(v)
        r.append(tuple(rj))
    return r


def check_q(v: int) -> int:
    """Section 4: every grid coordinate lies in [-2^30, 2^30]."""
    if not -Q_LIMIT <= v <= Q_LIMIT:
        raise corrupt("grid coordinate beyond 2^30")
    return v


def intra(r: list, topo: Topology) -> list:
    """Section 9: reconstruct a key frame's ``q`` from its residuals."""
    q = []
    for j in range(len(r)):
        Pj = topo.P[j]
        N = topo.N[j]
        K = len(N)
        out = []
        for axis in range(3):
            if len(Pj) > 0:
                nP = len(Pj)
                pred = (sum(q[a][axis] + q[b][axis] - q[c][axis] for (a, b, c) in Pj) + nP // 2) // nP
            elif K > 0:
                pred = (sum(q[u][axis] for u in N) + K // 2) // K
            elif j > 0:
                pred = q[j - 1][axis]
            else:
                pred = 0
            out.append(check_q(pred + r[j][axis]))
        q.append(tuple(out))
    return q


def inter(r: list, mode: int, b: list, e_prev: list, topo: Topology, P: int, weights: dict,
          stage: int = 0, T: list = None) -> tuple:
    """Section 10: reconstruct an inter frame from its base ``b`` (the previous frame,
    or section 14.3's base); returns ``(q, e)``.  ``stage`` and ``T``: section 15's first
    stage and turned offsets."""
    V = len(r)
    m = []
    e = []
    q = []
    miss_lin, miss_rot = [], []
    for j in range(V):
        N = topo.N[j]
        K = len(N)
        if K > 0:
            W = weights.get(topo.key[j])
            if W is None:
                raise corrupt("no PRED entry for a vertex's pattern key")
        mj, ej, qj = [], [], []
        lin = [(sum(W[k] * m[N[k]][axis] for k in range(K)) + (1 << (P - 1))) >> P if K > 0 else 0
               for axis in range(3)]
        avail = stage != 0 and T[j] is not None
        rot = [(sum(q[u][axis] for u in N) + T[j][axis] + K // 2) // K - b[j][axis] for axis in range(3)] \
            if avail else None
        if stage == 1:
            use = avail
        elif stage == 2:
            use = avail and sum(miss_rot[u] for u in N) < sum(miss_lin[u] for u in N)
        else:
            use = False
        for axis in range(3):
            mhat = rot[axis] if use else lin[axis]
            if mode == 1:
                ehat = e_prev[j][axis]
            elif mode == 2 and K > 0:
                ehat = (sum(e[u][axis] for u in N) + K // 2) // K
            else:
                ehat = 0
            ea = ehat + r[j][axis]
            ma = mhat + ea
            ej.append(ea)
            mj.append(ma)
            qj.append(check_q(b[j][axis] + ma))
        m.append(tuple(mj))
        e.append(tuple(ej))
        q.append(tuple(qj))
        miss_lin.append(sum(abs(mj[a] - lin[a]) for a in range(3)))
        miss_rot.append(sum(abs(mj[a] - rot[a]) for a in range(3)) if avail else miss_lin[-1])
    return q, e


def new_tables() -> dict:
    """Section 8.1: ``P_INTRA`` and ``P_INTER``, every entry 2048."""
    return {INTRA: Probs(TABLE_SIZE), INTER: Probs(TABLE_SIZE)}


def new_tables2() -> dict:
    """Section 16.4: ``P_INTRA`` and ``P_INTER`` of two-rate variables."""
    return {INTRA: TwoRateProbs(TABLE_SIZE2), INTER: TwoRateProbs(TABLE_SIZE2)}


def new_history(V: int) -> tuple:
    """Section 16.3: ``H`` and ``G``, all zero."""
    return [[0, 0, 0] for _ in range(V)], [[0, 0, 0] for _ in range(V)]
