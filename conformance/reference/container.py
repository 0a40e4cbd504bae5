"""Sections 1 (integers), 2 (container) and 3 (chunk payloads)."""

import json
import math
import struct
import zlib

from .errors import ReferenceDecodeError, corrupt

MAGIC = bytes([0x89, 0x4D, 0x53, 0x51, 0x0D, 0x0A, 0x1A, 0x0A])
KNOWN = ("HEAD", "CONN", "PRED", "FIDX", "TOOL", "RESC", "SHAP", "ROTN", "META", "SEGM")


class Reader:
    """Section 1: ``u8``/``u16``/``u32``/``u64``/``f64``/``varuint``/``svarint``
    on a byte string; reading past its end is corrupt."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data = bytes(data)
        self.pos = 0
        self.what = what

    def take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            raise corrupt(f"{self.what} is truncated")
        b = self.data[self.pos:self.pos + n]
        self.pos += n
        return b

    def u8(self) -> int:
        return self.take(1)[0]

    def u16(self) -> int:
        return int.from_bytes(self.take(2), "little")

    def u32(self) -> int:
        return int.from_bytes(self.take(4), "little")

    def u64(self) -> int:
        return int.from_bytes(self.take(8), "little")

    def f64(self) -> float:
        return struct.unpack("<d", self.take(8))[0]

    def varuint(self) -> int:
        """Section 1: unsigned LEB128, at most 10 bytes."""
        value = 0
        for i in range(10):
            b = self.u8()
            value |= (b & 0x7F) << (7 * i)
            if not b & 0x80:
                return value
        raise corrupt(f"{self.what}: varuint longer than 10 bytes")

    def svarint(self) -> int:
        """Section 1: zig-zag mapped varuint."""
        z = self.varuint()
        return z >> 1 if z % 2 == 0 else -((z + 1) >> 1)

    def at_end(self) -> bool:
        return self.pos == len(self.data)


def parse_container(data: bytes) -> list:
    """Section 2: check the container; return the chunks as ``(type, flags, payload)``
    in table order."""
    if 0 < len(data) < 8 and MAGIC.startswith(data):
        raise corrupt("stream truncated inside its magic")
    if len(data) < 8 or data[:8] != MAGIC:
        raise ReferenceDecodeError("not a meshseq stream (bad magic)", "not-a-stream")
    rd = Reader(data, "container")
    rd.take(8)
    major = rd.u8()
    rd.u8()          # minor: any 1.x is accepted (section 13)
    rd.u16()         # flags: reserved, ignored
    if major != 1:
        raise ReferenceDecodeError(f"unsupported major version {major}", "unsupported")
    chunk_count = rd.u32()
    if chunk_count > 1 << 20:
        raise ReferenceDecodeError("chunk count above 2^20", "limit")
    if chunk_count < 1:
        raise corrupt("chunk count is 0")
    if 16 + 28 * chunk_count + 4 > len(data):
        raise corrupt("chunk table is truncated")
    entries = []
    for _ in range(chunk_count):
        ctype = rd.take(4)
        cflags = rd.u32()
        offset = rd.u64()
        length = rd.u64()
        crc = rd.u32()
        entries.append((ctype, cflags, offset, length, crc))
    table_end = rd.pos
    table_crc = rd.u32()
    if zlib.crc32(data[:table_end]) != table_crc:
        raise corrupt("chunk table CRC mismatch")
    expected = rd.pos
    chunks = []
    for ctype, cflags, offset, length, crc in entries:
        if offset != expected or offset + length > len(data):
            raise corrupt("chunk payloads are not contiguous")
        payload = data[offset:offset + length]
        if zlib.crc32(payload) != crc:
            raise corrupt("chunk payload CRC mismatch")
        expected = offset + length
        try:
            name = ctype.decode("ascii")
        except UnicodeDecodeError:
            name = None
        if name not in KNOWN:
            if cflags & 1:
                raise ReferenceDecodeError(f"unknown REQUIRED chunk {ctype!r}", "unsupported")
            continue
        chunks.append((name, cflags, payload))
    if expected != len(data):
        raise corrupt("bytes after the last chunk payload")
    return chunks


def check_chunk_set(chunks: list) -> dict:
    """Section 3: exactly one HEAD, CONN, PRED, FIDX; at most one META; SEGM in order."""
    single = {}
    segms = []
    for name, _flags, payload in chunks:
        if name == "SEGM":
            segms.append(payload)
        elif name in single:
            raise corrupt(f"more than one {name} chunk")
        else:
            single[name] = payload
    for name in ("HEAD", "CONN", "PRED", "FIDX"):
        if name not in single:
            raise corrupt(f"no {name} chunk")
    single["SEGM"] = segms
    return single


def finite(x: float) -> bool:
    return math.isfinite(x)


def read_head(payload: bytes) -> dict:
    """Section 3.1: HEAD."""
    rd = Reader(payload, "HEAD")
    h = {}
    h["n_vertices"] = rd.varuint()
    h["n_faces"] = rd.varuint()
    h["n_frames"] = rd.varuint()
    h["bits"] = rd.u8()
    h["origin"] = (rd.f64(), rd.f64(), rd.f64())
    h["step"] = rd.f64()
    h["time_mode"] = rd.u8()
    if not 1 <= h["n_vertices"] <= 1 << 26:
        raise corrupt("n_vertices out of range")
    if not 0 <= h["n_faces"] <= 1 << 27:
        raise corrupt("n_faces out of range")
    if not 1 <= h["n_frames"] <= 1 << 24:
        raise corrupt("n_frames out of range")
    if not 6 <= h["bits"] <= 16:
        raise corrupt("bits out of range")
    if not all(finite(o) for o in h["origin"]):
        raise corrupt("origin not finite")
    step = h["step"]
    if not (finite(step) and step > 0
            and max(abs(o) for o in h["origin"]) + 2.0 ** 30 * step <= 3.4028234663852886e38):
        raise corrupt("step out of range")
    if h["time_mode"] == 0:
        fps = rd.f64()
        if not (finite(fps) and fps > 0):
            raise corrupt("fps out of range")
        h["fps"] = fps
        h["times"] = None
    elif h["time_mode"] == 1:
        times = [rd.f64() for _ in range(h["n_frames"])]
        if not all(finite(t) for t in times) or any(b <= a for a, b in zip(times, times[1:])):
            raise corrupt("times not finite and strictly increasing")
        h["fps"] = None
        h["times"] = times
    else:
        raise corrupt("time_mode out of range")
    h["keyframe_interval"] = rd.varuint()
    if not rd.at_end():
        raise corrupt("HEAD has bytes after its last field")
    return h


def read_pred(payload: bytes, n_vertices: int) -> tuple:
    """Section 3.3: PRED; returns ``(P, {key: [weights]})``."""
    rd = Reader(payload, "PRED")
    P = rd.u8()
    if P != 12:
        raise corrupt("weight_bits is not 12")
    n_patterns = rd.varuint()
    if n_patterns > n_vertices:
        raise corrupt("n_patterns out of range")
    table = {}
    last = -1
    for _ in range(n_patterns):
        k = rd.varuint()
        if not 1 <= k <= 8:
            raise corrupt("pattern k out of range")
        mask = rd.varuint()
        if not 0 <= mask <= (1 << (k * (k - 1) // 2)) - 1:
            raise corrupt("pattern mask out of range")
        weights = [rd.svarint() for _ in range(k)]
        if any(abs(w) > (1 << 15) - 1 for w in weights):
            raise corrupt("weight out of range")
        key = k << 28 | mask
        if key <= last:
            raise corrupt("pattern keys not strictly increasing")
        last = key
        table[key] = weights
    if not rd.at_end():
        raise corrupt("PRED has bytes after its last field")
    return P, table


def read_fidx(payload: bytes, n_frames: int) -> list:
    """Section 3.4: FIDX; returns ``first_frame`` per segment."""
    rd = Reader(payload, "FIDX")
    n_segments = rd.varuint()
    if not 1 <= n_segments <= n_frames:
        raise corrupt("n_segments out of range")
    firsts = []
    for s in range(n_segments):
        f = rd.varuint()
        if (s == 0 and f != 0) or (s > 0 and f <= firsts[-1]) or f >= n_frames:
            raise corrupt("segment first_frame out of order or range")
        firsts.append(f)
    if not rd.at_end():
        raise corrupt("FIDX has bytes after its last field")
    return firsts


META_MAX_DEPTH = 64


def json_depth(text: str) -> int:
    """Section 3.5: how deep arrays and objects nest in a JSON text (1 for ``{}``)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def not_json(name: str):
    """Section 3.5: ``NaN``, ``Infinity`` and ``-Infinity`` are not JSON."""
    raise ValueError(f"{name} is not JSON")


def json_number(token: str):
    """A JSON integer token; beyond Python's digit limit, its binary64 value."""
    return int(token) if len(token) <= 4000 else float(token)


def meta_integer(x):
    """Section 3.5: a JSON number whose binary64 value is an integer (not a boolean)."""
    if type(x) is int:
        return x
    if type(x) is float and math.isfinite(x) and x == math.floor(x):
        return int(x)
    return None


def read_meta(payload: bytes, n_vertices: int, n_faces: int) -> dict:
    """Section 3.5: META, a UTF-8 JSON object; returns ``{"name", "submeshes"}`` with
    the defaults filled in."""
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError:
        raise corrupt("META is not UTF-8") from None
    if json_depth(text) > META_MAX_DEPTH:
        raise ReferenceDecodeError("META nests deeper than 64 levels", "limit")
    try:
        meta = json.loads(text, parse_constant=not_json, parse_int=json_number)
    except ValueError:
        raise corrupt("META is not JSON") from None
    if not isinstance(meta, dict):
        raise corrupt("META is not a JSON object")
    name = meta.get("name", "")
    subs = meta.get("submeshes", [])
    if not isinstance(name, str) or not isinstance(subs, list):
        raise corrupt("META name or submeshes of the wrong type")
    required = ("name", "vertex_start", "vertex_count", "face_start", "face_count")
    defaults = {"mesh_name": "", "primitive": 0}
    out = []
    for sub in subs:
        if not isinstance(sub, dict):
            raise corrupt("META sub-mesh is not an object")
        if any(k not in sub for k in required) or any(k not in required and k not in defaults for k in sub):
            raise corrupt("META sub-mesh lacks a field or has an unknown one")
        entry = dict(defaults)
        entry.update(sub)
        ints = ("primitive", "vertex_start", "vertex_count", "face_start", "face_count")
        if not isinstance(entry["name"], str) or not isinstance(entry["mesh_name"], str):
            raise corrupt("META sub-mesh name of the wrong type")
        for k in ints:
            entry[k] = meta_integer(entry[k])
            if entry[k] is None:
                raise corrupt("META sub-mesh number is not an integer")
        if (min(entry[k] for k in ints[1:]) < 0 or entry["vertex_start"] + entry["vertex_count"] > n_vertices
                or entry["face_start"] + entry["face_count"] > n_faces):
            raise corrupt("META sub-mesh range outside the sequence")
        out.append(entry)
    return {"name": name, "submeshes": out}


def read_tool(payload: bytes) -> int:
    """Section 14.1: TOOL; returns R."""
    rd = Reader(payload, "TOOL")
    R = rd.varuint()
    if not 2 <= R <= 255:
        raise corrupt("TOOL references outside 2 .. 255")
    if not rd.at_end():
        raise corrupt("bytes after the TOOL fields")
    return R


def read_resc(payload: bytes) -> None:
    """Section 16.1: RESC has an empty payload."""
    if len(payload) != 0:
        raise corrupt("RESC payload is not empty")


def read_shap(payload: bytes, n_frames: int) -> tuple:
    """Section 17.1: SHAP's fields; returns ``(K, F, G, w, coded)``, ``w[t][k]`` the weights."""
    rd = Reader(payload, "SHAP")
    K = rd.varuint()
    if not 1 <= K <= 16:
        raise corrupt("SHAP n_shapes outside 1 .. 16")
    F, G = rd.u8(), rd.u8()
    if F > 8 or G > 16:
        raise corrupt("SHAP shape_bits above 8 or weight_bits above 16")
    w = []
    for t in range(n_frames):
        row = []
        for k in range(K):
            d = rd.svarint()
            if not -(1 << 18) <= d <= 1 << 18:
                raise corrupt("SHAP weight difference outside -2^18 .. 2^18")
            before = w[t - 1][k] if t >= 1 else 0
            before2 = w[t - 2][k] if t >= 2 else 0
            value = d + 2 * before - before2
            if abs(value) > 1 << 16:
                raise corrupt("SHAP weight beyond 2^16 in magnitude")
            row.append(value)
        w.append(row)
    return K, F, G, w, rd.data[rd.pos:]


def read_segm(payload: bytes, first: int, count: int, R, shapes: bool = False, rotn: bool = False) -> tuple:
    """Section 3.6 (and 14.2 when the stream has TOOL, ``R`` not None; base kind 3 of
    17.2 when it has SHAP, ``shapes``; 15.1 with ROTN): SEGM; returns ``(modes, coded)``,
    each mode an ``(error_mode, base_kind, distance, first_stage)`` tuple."""
    rd = Reader(payload, "SEGM")
    if rd.varuint() != first:
        raise corrupt("SEGM first_frame differs from FIDX")
    if rd.varuint() != count:
        raise corrupt("SEGM frame_count differs from FIDX")
    if R is None:
        modes = [(m, 0, 1, 0) for m in rd.take(count - 1)]
        if any(m[0] > 2 for m in modes):
            raise corrupt("error-prediction mode out of range")
        return modes, rd.data[rd.pos:]
    modes = []
    for i in range(1, count):
        byte = rd.u8()
        error_mode = byte & 3
        kind = (byte >> 2) & 3
        stage = (byte >> 4) & 3 if rotn else 0
        if byte >> (6 if rotn else 4) != 0 or error_mode == 3 or (kind == 3 and not shapes) or stage == 3:
            raise corrupt("frame mode byte out of range")
        if stage != 0 and (kind != 0 or i < 2):
            raise corrupt("rotation first stage without a previous-frame base and two earlier frames")
        distance = 1
        if kind == 1:
            distance = rd.u8()
            if distance < 2 or distance > min(R, i):
                raise corrupt("reference distance out of range")
        if kind == 2 and i < 2:
            raise corrupt("extrapolation in the segment's first inter frame")
        modes.append((error_mode, kind, distance, stage))
    return modes, rd.data[rd.pos:]
