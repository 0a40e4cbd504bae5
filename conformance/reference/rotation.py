"""Section 15 (1.2): the rotation-aware first stage, written from the spec text."""

FRAME_BITS = 14


def bitlength(x: int) -> int:
    return x.bit_length()


def isqrt(n: int) -> int:
    """Section 15.2: the largest s with s * s <= n."""
    s = 0
    bit = 1 << (2 * ((n.bit_length() + 1) // 2))
    while bit:
        if (s + bit) * (s + bit) <= n:
            s += bit
        bit >>= 1
    return s


def rdiv(a: int, b: int) -> int:
    return (2 * a + b) // (2 * b)


def normalise(v: tuple):
    """Section 15.2: v times a power of two so that max |v_i| has FRAME_BITS bits; None if v = 0."""
    big = max(abs(c) for c in v)
    if big == 0:
        return None
    s = bitlength(big) - FRAME_BITS
    return tuple(c >> s for c in v) if s > 0 else tuple(c * (1 << -s) for c in v)


def cross(a: tuple, b: tuple) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def sub(p: list, u: int, v: int) -> tuple:
    return tuple(p[u][a] - p[v][a] for a in range(3))


def l1(v: tuple) -> int:
    return sum(abs(c) for c in v)


def points(ring: list, A: list):
    """Section 15.2: the ring points (um, un, uk) chosen in frame A, or None."""
    K = len(ring)
    if K < 3:
        return None
    best, pair = 0, None
    for m in range(K):
        for n in range(m + 1, K):
            d = l1(sub(A, ring[n], ring[m]))
            if d > best:
                best, pair = d, (m, n)
    if pair is None:
        return None
    m, n = pair
    x = normalise(sub(A, ring[n], ring[m]))
    best, third = 0, None
    for k in range(K):
        if k in (m, n):
            continue
        b = normalise(sub(A, ring[k], ring[m]))
        if b is None:
            continue
        d = l1(cross(x, b))
        if d > best:
            best, third = d, k
    if third is None:
        return None
    return ring[m], ring[n], ring[third]


def frame(X: list, um: int, un: int, uk: int):
    """Section 15.2: rows x, y, z and their lengths in frame X, or None if degenerate."""
    x = normalise(sub(X, un, um))
    b = normalise(sub(X, uk, um))
    if x is None or b is None:
        return None
    z = normalise(cross(x, b))
    if z is None:
        return None
    y = normalise(cross(z, x))
    if y is None:
        return None
    rows = (x, y, z)
    return rows, tuple(isqrt(sum(c * c for c in f)) for f in rows)


def turned_offsets(Q2: list, Q1: list, ring: list, N: list) -> list:
    """Section 15.3: per rank, the turned offset T(j), or None where ROTATION is unavailable."""
    out = []
    for j in range(len(Q1)):
        K = len(N[j])
        pts = points(ring[j], Q2) if K > 0 else None
        fa = frame(Q2, *pts) if pts else None
        fb = frame(Q1, *pts) if fa else None
        if fb is None:
            out.append(None)
            continue
        (ra, la), (rb, lb) = fa, fb
        D = tuple(K * Q1[j][a] - sum(Q1[u][a] for u in N[j]) for a in range(3))
        T = [0, 0, 0]
        for i in range(3):
            s = rdiv(sum(D[a] * ra[i][a] for a in range(3)), la[i])
            for a in range(3):
                T[a] += rdiv(s * rb[i][a], lb[i])
        out.append(tuple(T))
    return out
