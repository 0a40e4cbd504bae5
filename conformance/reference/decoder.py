"""Section 11: the decoding process, and the limits of section 12."""

import numpy as np

from .connectivity import decode_connectivity
from .container import (check_chunk_set, parse_container, read_fidx, read_head, read_meta, read_pred, read_resc,
                        read_segm, read_shap, read_tool)
from .errors import ReferenceDecodeError, corrupt
from .geometry import INTER, INTRA, Topology, intra, inter, new_history, new_tables, new_tables2, residuals, residuals2
from .rangecoder import RangeDecoder
from .rotation import turned_offsets


def dequantise(q: tuple, origin: tuple, step: float) -> tuple:
    """Section 4: ``float32(origin + q * step)``, evaluated in binary64."""
    return tuple(np.float32(origin[a] + float(q[a]) * step) for a in range(3))


def output_frame(q: list, order: list, origin: tuple, step: float) -> tuple:
    """Section 11, "output frame from q": ``out[order[j]] = q[j]`` (grid and float32)."""
    V = len(order)
    grid = [None] * V
    for j in range(V):
        grid[order[j]] = q[j]
    return grid, [dequantise(g, origin, step) for g in grid]


def check_limits(data: bytes, head: dict, conn: bytes) -> None:
    """Section 12: limits checked before decoding what the fields announce."""
    V, F, T = head["n_vertices"], head["n_faces"], head["n_frames"]
    if F > 4096 * (len(conn) + 64):
        raise ReferenceDecodeError("face count exceeds 4096 x (CONN length + 64)", "limit")
    if V * T > 4096 * len(data):
        raise ReferenceDecodeError("vertices x frames exceeds 4096 x stream length", "limit")


def check_segment_limits(V: int, n_frames: int, firsts: list, segms: list) -> None:
    """Section 12: per segment, vertices x frames at most 4096 x (SEGM length + 64)."""
    for s, payload in enumerate(segms):
        count = (firsts[s + 1] if s + 1 < len(firsts) else n_frames) - firsts[s]
        if V * count > 4096 * (len(payload) + 64):
            raise ReferenceDecodeError("segment vertices x frames exceeds 4096 x (SEGM length + 64)", "limit")


def low_rank_base(shap: tuple, t: int) -> list:
    """Section 17.2: the low-rank base of frame ``t``."""
    K, F, G, w, M, S = shap
    h = F + G
    b = []
    for j in range(len(M)):
        triple = []
        for a in range(3):
            total = sum(w[t][k] * S[k][j][a] for k in range(K))
            value = M[j][a] + ((total + (2 ** h) // 2) >> h)
            if abs(value) > 1 << 31:
                raise corrupt("low-rank base beyond 2^31")
            triple.append(value)
        b.append(tuple(triple))
    return b


def decode_shap(payload: bytes, n_frames: int, V: int, topo: Topology) -> tuple:
    """Section 17.1: ``(K, F, G, w, M, S)`` from a SHAP chunk, its limit checked first."""
    K, F, G, w, coded = read_shap(payload, n_frames)
    if V * (K + 1) > 4096 * (len(payload) + 64):
        raise ReferenceDecodeError("SHAP shapes exceed 4096 x (SHAP length + 64)", "limit")
    rc = RangeDecoder(coded)
    tables = new_tables()
    zero = [(0, 0, 0)] * V
    fields = [intra(residuals(rc, tables, INTRA, zero, topo), topo) for _ in range(K + 1)]
    return K, F, G, w, fields[0], fields[1:]


def base(kind: int, distance: int, Q: list, shap: tuple | None = None, t: int = 0) -> list:
    """Section 14.3 (and 17.2): the base of inter frame ``t``; ``Q[d - 1]`` is the frame d back."""
    if kind == 3:
        return low_rank_base(shap, t)
    if kind == 0:
        return Q[0]
    if kind == 1:
        return Q[distance - 1]
    return [tuple(2 * Q[0][j][a] - Q[1][j][a] for a in range(3)) for j in range(len(Q[0]))]


def check_parallelogram_work(faces: list, V: int, F: int) -> None:
    """Sections 6 and 12 (1.1): the sum over edges of m(e)^2, m(e) the proper faces
    having edge e among their sides, is at most 16 (V + F) + 65536."""
    m = {}
    for (a, b, c) in faces:
        if a != b and b != c and c != a:
            for x, y in ((a, b), (b, c), (c, a)):
                e = (min(x, y), max(x, y))
                m[e] = m.get(e, 0) + 1
    if sum(k * k for k in m.values()) > 16 * (V + F) + 65536:
        raise ReferenceDecodeError("faces share edges beyond the parallelogram work limit", "limit")


def decode(data: bytes) -> dict:
    """Section 11, ``decode(stream)``.

    Returns a dict with ``faces`` (list of index triples, output order), ``grid_frames``
    (per frame, a list of ``(x, y, z)`` int triples in index order), ``float_frames``
    (the same as ``numpy.float32`` triples), ``order``, ``header``, ``meta`` and
    ``segment_starts``.  Raises ``ReferenceDecodeError``.
    """
    data = bytes(data)
    chunks = check_chunk_set(parse_container(data))
    head = read_head(chunks["HEAD"])
    V, F, n_frames = head["n_vertices"], head["n_faces"], head["n_frames"]
    check_limits(data, head, chunks["CONN"])
    firsts = read_fidx(chunks["FIDX"], n_frames)
    segms = chunks["SEGM"]
    if len(segms) != len(firsts):
        raise corrupt("SEGM chunk count differs from FIDX")
    check_segment_limits(V, n_frames, firsts, segms)
    faces, order = decode_connectivity(chunks["CONN"], V, F)
    check_parallelogram_work(faces, V, F)
    topo = Topology(faces, order)
    P, weights = read_pred(chunks["PRED"], V)
    meta = read_meta(chunks["META"], V, F) if "META" in chunks else None
    R = read_tool(chunks["TOOL"]) if "TOOL" in chunks else None
    adaptive = "RESC" in chunks
    if adaptive:
        read_resc(chunks["RESC"])
    shap = decode_shap(chunks["SHAP"], n_frames, V, topo) if "SHAP" in chunks else None
    rotn = "ROTN" in chunks
    if rotn and (R is None or len(chunks["ROTN"]) != 0):
        raise corrupt("ROTN without TOOL, or ROTN with a payload")
    origin, step = head["origin"], head["step"]
    grid_frames, float_frames = [], []
    zero = [(0, 0, 0)] * V
    for s, payload in enumerate(segms):
        first = firsts[s]
        count = (firsts[s + 1] if s + 1 < len(firsts) else n_frames) - first
        modes, coded = read_segm(payload, first, count, R, shap is not None, rotn)
        rc = RangeDecoder(coded)
        if adaptive:   # section 16: two-rate variables and the residual history, fresh per segment
            tables, history = new_tables2(), new_history(V)

            def decode_residuals(kind, prev):
                return residuals2(rc, tables, kind, prev, topo, history)
        else:
            tables = new_tables()

            def decode_residuals(kind, prev):
                return residuals(rc, tables, kind, prev, topo)
        r = decode_residuals(INTRA, zero)
        q = intra(r, topo)
        for out, frame in zip((grid_frames, float_frames), output_frame(q, order, origin, step)):
            out.append(frame)
        e_prev, r_prev = zero, zero
        Q = [q]
        for i in range(1, count):
            r = decode_residuals(INTER, r_prev)
            error_mode, kind, distance, stage = modes[i - 1]
            T = turned_offsets(Q[1], Q[0], topo.ring, topo.N) if stage else None
            q, e = inter(r, error_mode, base(kind, distance, Q, shap, first + i), e_prev, topo, P, weights, stage, T)
            for out, frame in zip((grid_frames, float_frames), output_frame(q, order, origin, step)):
                out.append(frame)
            Q = [q] + Q[:(R or 1) - 1]
            e_prev, r_prev = e, r
    return {"faces": faces, "grid_frames": grid_frames, "float_frames": float_frames, "order": order,
            "header": head, "meta": meta, "segment_starts": firsts}
