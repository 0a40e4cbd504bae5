"""Encoder and decoder of whole streams: the chunks of spec 1.0 and their order.

Chunks (all but META are REQUIRED): HEAD sequence parameters; CONN connectivity; PRED
first-stage weight table; FIDX first frame of each segment; TOOL (1.1, only when a
frame uses a temporal prediction tool) how far back a frame's base may lie; META name
and sub-meshes (JSON); SEGM one per segment: a key frame and the inter frames up to the
next key frame, range coded with models reset at the segment start, so decoding can
begin at any segment.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import BinaryIO

import numpy as np

from . import container
from .bytesio import ByteReader, ByteWriter, write_atomically
from .connectivity import Connectivity, canonical_faces, decode_connectivity, encode_connectivity
from .errors import CorruptStreamError, LimitExceededError, UnsupportedVersionError
from .inter import (MASK_BITS, MODE_NAMES, MODE_NONE, WEIGHT_BITS, WEIGHT_LIMIT, WeightTable,
                    MotionStatistics, first_stage, inter_reconstruct, mode_residuals, threshold_mode)
from .intra import intra_reconstruct, intra_residuals
from .model import MAX_FACES, MAX_FRAMES, MAX_VERTICES, MeshSequence, SubMesh
from .options import EncodeOptions
from .quantize import COORD_LIMIT, Grid
from .rangecoder import BitDecoder, BitEncoder
from .residuals import INTER, INTRA, ResidualModel, decode_residuals, encode_residuals, residuals_cost
from .temporal import (BASE_NAMES, EXTRAPOLATION, MIN_REFERENCES, PREVIOUS, REFERENCE, FrameMode, base_frame,
                       read_frame_modes, read_tool, write_frame_modes, write_tool)
from .topology import MAX_NEIGHBOURS, Topology, build_topology

Progress = Callable[[int, int], None]

#: A vertex-frame costs at least 1/MAX_EXPANSION byte; larger claims are refused unread.
MAX_EXPANSION = 4096
#: The largest 10-byte varuint, the only bound of an informative field (spec section 1).
MAX_INFORMATIVE = (1 << 70) - 1
TIME_FPS, TIME_EXPLICIT = 0, 1
FLOAT32_MAX = float(np.finfo(np.float32).max)
FIXED_MODES = {"none": 0, "temporal": 1, "spatial": 2}


@dataclass(frozen=True)
class Header:
    n_vertices: int
    n_faces: int
    n_frames: int
    grid: Grid
    fps: float
    times: np.ndarray | None
    keyframe_interval: int


# ---------------------------------------------------------------- chunk payloads

def _write_head(h: Header) -> bytes:
    w = ByteWriter()
    w.varuint(h.n_vertices)
    w.varuint(h.n_faces)
    w.varuint(h.n_frames)
    w.u8(h.grid.bits)
    for value in h.grid.origin:
        w.f64(value)
    w.f64(h.grid.step)
    if h.times is None:
        w.u8(TIME_FPS)
        w.f64(h.fps)
    else:
        w.u8(TIME_EXPLICIT)
        for t in h.times:
            w.f64(float(t))
    w.varuint(h.keyframe_interval)
    return w.getvalue()


def _read_head(payload: memoryview) -> Header:
    r = ByteReader(payload, "HEAD chunk")
    n_vertices = r.varuint(MAX_VERTICES, "vertex count")
    n_faces = r.varuint(MAX_FACES, "face count")
    n_frames = r.varuint(MAX_FRAMES, "frame count")
    if n_vertices == 0 or n_frames == 0:
        raise CorruptStreamError("HEAD chunk: a stream needs at least one vertex and one frame")
    bits = r.u8()
    if not 6 <= bits <= 16:
        raise CorruptStreamError(f"HEAD chunk: quantisation bits {bits} outside 6..16")
    origin = (r.f64(), r.f64(), r.f64())
    step = r.f64()
    if not all(np.isfinite(origin)) or not (np.isfinite(step) and step > 0):
        raise CorruptStreamError("HEAD chunk: grid origin/step must be finite with step > 0")
    if max(abs(v) for v in origin) + COORD_LIMIT * step > FLOAT32_MAX:
        raise CorruptStreamError("HEAD chunk: the grid reaches beyond the float32 range")
    time_mode = r.u8()
    fps, times = 30.0, None
    if time_mode == TIME_FPS:
        fps = r.f64()
        if not (np.isfinite(fps) and fps > 0):
            raise CorruptStreamError("HEAD chunk: fps must be positive")
    elif time_mode == TIME_EXPLICIT:
        times = np.frombuffer(r.take(8 * n_frames), dtype="<f8").astype(np.float64)
        if not np.isfinite(times).all() or np.any(np.diff(times) <= 0):
            raise CorruptStreamError("HEAD chunk: frame times must be finite and increasing")
        fps = float((n_frames - 1) / (times[-1] - times[0])) if n_frames > 1 else 30.0
    else:
        raise CorruptStreamError(f"HEAD chunk: unknown time mode {time_mode}")
    keyframe_interval = r.varuint(MAX_INFORMATIVE, "key-frame interval")  # informative: any varuint
    r.expect_end()
    return Header(n_vertices, n_faces, n_frames, Grid(origin, step, bits), fps, times, keyframe_interval)


def _write_pred(table: WeightTable) -> bytes:
    w = ByteWriter()
    w.u8(WEIGHT_BITS)
    w.varuint(len(table.keys))
    for key, weights in zip(table.keys, table.weights):
        w.varuint(int(key >> MASK_BITS))
        w.varuint(int(key & ((1 << MASK_BITS) - 1)))
        for value in weights:
            w.svarint(int(value))
    return w.getvalue()


def _read_pred(payload: memoryview, n_vertices: int) -> WeightTable:
    r = ByteReader(payload, "PRED chunk")
    if r.u8() != WEIGHT_BITS:
        raise CorruptStreamError(f"PRED chunk: weight precision must be {WEIGHT_BITS} bits")
    count = r.varuint(min(n_vertices, r.remaining), "pattern count")
    keys, weights = [], []
    for _ in range(count):
        k = r.varuint(MAX_NEIGHBOURS, "neighbour count")
        if k == 0:
            raise CorruptStreamError("PRED chunk: pattern with no neighbours")
        mask = r.varuint((1 << (k * (k - 1) // 2)) - 1, "pattern mask")
        keys.append((k << MASK_BITS) | mask)
        weights.append(np.array([r.svarint(WEIGHT_LIMIT, "weight") for _ in range(k)], dtype=np.int64))
    r.expect_end()
    keys_arr = np.array(keys, dtype=np.int64)
    if np.any(np.diff(keys_arr) <= 0):
        raise CorruptStreamError("PRED chunk: pattern keys must be strictly increasing")
    return WeightTable(keys_arr, tuple(weights))


def _write_fidx(starts: list[int]) -> bytes:
    w = ByteWriter()
    w.varuint(len(starts))
    for s in starts:
        w.varuint(s)
    return w.getvalue()


def _read_fidx(payload: memoryview, n_frames: int) -> list[int]:
    r = ByteReader(payload, "FIDX chunk")
    count = r.varuint(n_frames, "segment count")
    starts = [r.varuint(n_frames - 1, "segment start") for _ in range(count)]
    r.expect_end()
    if not starts or starts[0] != 0 or any(b <= a for a, b in zip(starts, starts[1:])):
        raise CorruptStreamError("FIDX chunk: segment starts must begin at 0 and increase")
    return starts


def _write_meta(seq: MeshSequence, submeshes: tuple[SubMesh, ...]) -> bytes:
    meta = {"name": seq.name, "submeshes": [sub.__dict__ for sub in submeshes]}
    return json.dumps(meta, separators=(",", ":"), sort_keys=True).encode("utf-8")


def _read_meta(payload: memoryview, n_vertices: int, n_faces: int) -> tuple[str, tuple[SubMesh, ...]]:
    try:
        meta = json.loads(bytes(payload).decode("utf-8"))
        subs = tuple(SubMesh(**entry) for entry in meta.get("submeshes", []))
        name = str(meta.get("name", ""))
    except (ValueError, TypeError, AttributeError) as exc:
        raise CorruptStreamError(f"META chunk is not valid: {exc}") from None
    for sub in subs:
        if (min(sub.vertex_start, sub.vertex_count, sub.face_start, sub.face_count) < 0
                or sub.vertex_start + sub.vertex_count > n_vertices or sub.face_start + sub.face_count > n_faces):
            raise CorruptStreamError(f"META chunk: sub-mesh {sub.name!r} lies outside the sequence")
    return name, subs


# ---------------------------------------------------------------- encoder

def _canonical_face_ranges(seq: MeshSequence) -> tuple[SubMesh, ...] | None:
    """Sub-meshes re-pointed at the canonical face order, or None if a range would break."""
    if not seq.submeshes:
        return ()
    position = canonical_faces(seq.faces)[1]
    result = []
    for sub in seq.submeshes:
        pos = np.sort(position[sub.face_start:sub.face_start + sub.face_count])
        if len(pos) and pos[-1] - pos[0] + 1 != len(pos):
            return None
        start = int(pos[0]) if len(pos) else 0
        result.append(SubMesh(sub.name, sub.vertex_start, sub.vertex_count, start, sub.face_count,
                              sub.mesh_name, sub.primitive))
    return tuple(result)


#: Inter frames sampled to choose the weights when ``weights="auto"``.
AUTO_SAMPLE_FRAMES = 8


def _motion(q_rank: np.ndarray, count: int) -> np.ndarray:
    """Frame-to-frame motion at ``count`` evenly spaced frames (all of them when there
    are no more), computed without holding the motion of the whole sequence."""
    n_motion = len(q_rank) - 1
    if n_motion <= count:
        return np.diff(q_rank, axis=0)
    picks = np.unique(np.linspace(0, n_motion - 1, count).round().astype(np.int64))
    return q_rank[picks + 1] - q_rank[picks]


def _choose_weights(q_rank: np.ndarray, topo: Topology, mode: str) -> WeightTable:
    """The weight table of ``mode``; for "auto", the candidate whose sampled frames cost least."""
    statistics = MotionStatistics(_motion(q_rank, MotionStatistics.MAX_FRAMES), topo)
    if mode != "auto":
        return statistics.table(mode)
    if len(q_rank) == 1:
        return statistics.table("uniform")
    sample = _motion(q_rank, AUTO_SAMPLE_FRAMES)
    zeros = np.zeros_like(q_rank[0])
    best, best_bits = None, np.inf
    for candidate in ("lagrange", "fitted", "uniform"):
        table = statistics.table(candidate)
        w_flat = table.per_neighbour(topo)
        bits = sum(residuals_cost(ResidualModel(), INTER, m - first_stage(m, topo, w_flat), topo.nbr_indptr,
                                  topo.nbr_indices, zeros) for m in sample)
        if bits < best_bits:
            best, best_bits = table, bits
    return best


def _segment_starts(n_frames: int, interval: int) -> list[int]:
    return list(range(0, n_frames, interval)) if interval > 0 else [0]


def _error_modes(options: EncodeOptions, errors: np.ndarray, previous: np.ndarray, first_inter: bool) -> list[int]:
    """The error-prediction modes the encoder may pick for one frame and base."""
    if options.error_prediction in FIXED_MODES:
        return [FIXED_MODES[options.error_prediction]]
    if first_inter:
        return [MODE_NONE]
    if options.error_prediction == "thresholds":
        return [threshold_mode(errors, previous, *options.thresholds)]
    return [0, 1, 2]


#: Reference frames closest to a frame (L1 distance) whose cost is compared exactly.
REFERENCE_SHORTLIST = 3
#: (base, mode) candidates of a frame priced exactly, after a cheap first ranking.
PRICED_CANDIDATES = 3


def _candidate_bases(q_rank: np.ndarray, start: int, t: int, options: EncodeOptions) -> list[FrameMode]:
    """Bases worth pricing for frame t: the previous frame, the extrapolation and the
    earlier frames of the segment (up to ``options.references`` back) closest to frame t."""
    i = t - start
    bases = [FrameMode(MODE_NONE)]
    if options.extrapolation and i >= 2:
        bases.append(FrameMode(MODE_NONE, EXTRAPOLATION, 2))
    depth = min(options.references, i)
    if depth >= 2:
        distances = np.arange(2, depth + 1)
        l1 = [int(np.abs(q_rank[t] - q_rank[t - d]).sum()) for d in distances]
        for k in np.argsort(l1, kind="stable")[:REFERENCE_SHORTLIST]:
            bases.append(FrameMode(MODE_NONE, REFERENCE, int(distances[k])))
    return bases


def _rough_bits(residuals: np.ndarray) -> int:
    """A cheap ranking of residual candidates: the coder's decision count (zero flags and
    twice each magnitude's bit length)."""
    return residuals.size + 2 * int(np.frexp(residuals.astype(np.float64))[1].sum())


def _frame_residuals(mode: FrameMode, frame: np.ndarray, history: list[np.ndarray], topo: Topology,
                     w_flat: np.ndarray, prev_errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(error vectors, residuals) of a frame coded with ``mode``."""
    motion = frame - base_frame(mode, history)
    errors = motion - first_stage(motion, topo, w_flat)
    return errors, mode_residuals(errors, prev_errors, topo)[mode.error_mode]


def _choose_frame_mode(options: EncodeOptions, q_rank: np.ndarray, start: int, t: int, history: list[np.ndarray],
                       topo: Topology, w_flat: np.ndarray, model: ResidualModel, prev_errors: np.ndarray,
                       prev_r: np.ndarray) -> FrameMode:
    """The (base, error mode) of frame t whose residuals the coder prices cheapest, among
    the few that a cheap first ranking keeps."""
    candidates = []
    for base in _candidate_bases(q_rank, start, t, options):
        motion = q_rank[t] - base_frame(base, history)
        errors = motion - first_stage(motion, topo, w_flat)
        by_mode = mode_residuals(errors, prev_errors, topo)
        for mode in _error_modes(options, errors, prev_errors, t == start + 1):
            candidates.append((FrameMode(mode, base.base, base.distance), by_mode[mode]))
    if len(candidates) == 1:
        return candidates[0][0]
    if len(candidates) > PRICED_CANDIDATES:
        candidates.sort(key=lambda c: _rough_bits(c[1]))
        candidates = candidates[:PRICED_CANDIDATES]
    costs = [residuals_cost(model, INTER, r, topo.nbr_indptr, topo.nbr_indices, prev_r) for _m, r in candidates]
    return candidates[int(np.argmin(costs))][0]


def _encode_segment(q_rank: np.ndarray, start: int, stop: int, topo: Topology, w_flat: np.ndarray,
                    options: EncodeOptions, progress: Callable[[], None]) -> tuple[bytes, list[FrameMode]]:
    """Code one segment greedily, each inter frame with the mode ``_choose_frame_mode``
    picks.  Returns the range-coded bytes and the modes."""
    enc = BitEncoder(capacity_decisions=8 * 3 * q_rank.shape[1])
    model = ResidualModel()
    zeros = np.zeros_like(q_rank[0])
    encode_residuals(enc, model, INTRA, intra_residuals(q_rank[start], topo), topo.nbr_indptr,
                     topo.nbr_indices, zeros)
    progress()
    modes = []
    prev_errors, prev_r = zeros, zeros
    for t in range(start + 1, stop):
        history = [q_rank[t - d] for d in range(1, min(t - start, max(options.references, 2)) + 1)]
        mode = _choose_frame_mode(options, q_rank, start, t, history, topo, w_flat, model, prev_errors, prev_r)
        errors, residuals = _frame_residuals(mode, q_rank[t], history, topo, w_flat, prev_errors)
        encode_residuals(enc, model, INTER, residuals, topo.nbr_indptr, topo.nbr_indices, prev_r)
        modes.append(mode)
        prev_errors, prev_r = errors, residuals
        progress()
    return enc.finish(), modes


def _segm_payload(start: int, stop: int, modes: list[FrameMode], coded: bytes, with_tools: bool) -> bytes:
    w = ByteWriter()
    w.varuint(start)
    w.varuint(stop - start)
    write_frame_modes(w, modes, with_tools)
    w.raw(coded)
    return w.getvalue()


def encode(seq: MeshSequence, options: EncodeOptions | None = None, progress: Progress | None = None) -> bytes:
    """Compress a mesh sequence into a meshseq 1.0 stream."""
    options = options or EncodeOptions()
    if not isinstance(seq, MeshSequence):
        raise TypeError("encode() takes a MeshSequence")
    grid = Grid.for_frame(seq.positions[0], options.bits)
    conn_payload, connectivity = encode_connectivity(seq.faces, seq.n_vertices, options.keep_face_order)
    submeshes = seq.submeshes
    if not options.keep_face_order and seq.submeshes:
        remapped = _canonical_face_ranges(seq)
        if remapped is None:
            conn_payload, connectivity = encode_connectivity(seq.faces, seq.n_vertices, True)
        else:
            submeshes = remapped
    topo = build_topology(connectivity.faces, connectivity.order)
    # The one whole-sequence array the encoder holds: grid coordinates in rank order.
    q_rank = np.empty(seq.positions.shape, dtype=np.int64)
    for t, frame in enumerate(seq.positions):
        q_rank[t] = grid.quantize(frame[connectivity.order], t)
    table = _choose_weights(q_rank, topo, options.weights)
    w_flat = table.per_neighbour(topo)
    header = Header(seq.n_vertices, seq.n_faces, seq.n_frames, grid, seq.fps, seq.times, options.keyframe_interval)
    starts = _segment_starts(seq.n_frames, options.keyframe_interval)
    done = [0]

    def tick() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], seq.n_frames)

    segments = []
    for i, start in enumerate(starts):
        stop = starts[i + 1] if i + 1 < len(starts) else seq.n_frames
        segments.append((start, stop, *_encode_segment(q_rank, start, stop, topo, w_flat, options, tick)))
    # TOOL (and minor version 1) only when a frame needs it: otherwise a 1.0 stream.
    depth = max((m.depth for *_range, _coded, modes in segments for m in modes if m.base != PREVIOUS), default=0)
    chunks = [(b"HEAD", container.FLAG_REQUIRED, _write_head(header)),
              (b"CONN", container.FLAG_REQUIRED, conn_payload),
              (b"PRED", container.FLAG_REQUIRED, _write_pred(table)),
              (b"FIDX", container.FLAG_REQUIRED, _write_fidx(starts))]
    if depth:
        chunks.append((b"TOOL", container.FLAG_REQUIRED, write_tool(max(depth, MIN_REFERENCES))))
    if seq.name or submeshes:
        chunks.append((b"META", 0, _write_meta(seq, submeshes)))
    for start, stop, coded, modes in segments:
        chunks.append((b"SEGM", container.FLAG_REQUIRED, _segm_payload(start, stop, modes, coded, depth > 0)))
    return container.pack(chunks, (1, 1) if depth else (1, 0))


# ---------------------------------------------------------------- decoder

KNOWN_CHUNKS = {b"HEAD", b"CONN", b"PRED", b"FIDX", b"TOOL", b"META", b"SEGM"}


class _Source:
    """Chunk access over in-memory bytes or a seekable binary file."""

    def __init__(self, source: bytes | bytearray | memoryview | str | os.PathLike | BinaryIO) -> None:
        self._file = None
        self._owned = False
        if isinstance(source, (bytes, bytearray, memoryview)):
            self._data = memoryview(source)
            self.size = len(self._data)
            head = self._data
        else:
            if isinstance(source, (str, os.PathLike)):
                self._file = open(source, "rb")
                self._owned = True
            else:
                self._file = source
            self._file.seek(0, os.SEEK_END)
            self.size = self._file.tell()
            self._file.seek(0)
            head = self._file.read(container.HEADER_SIZE)
            if len(head) == container.HEADER_SIZE and head[:8] == container.MAGIC:
                count = int.from_bytes(head[12:16], "little")
                if 0 < count <= container.MAX_CHUNKS:
                    head += self._file.read(container.table_size(count) - container.HEADER_SIZE)
        self.version, self.entries = container.read_table(head, self.size)

    def payload(self, entry) -> memoryview:
        _ctype, _flags, offset, length, _crc = entry
        if self._file is None:
            data = self._data[offset:offset + length]
        else:
            self._file.seek(offset)
            data = memoryview(self._file.read(length))
        return container.checked_payload(entry, data)

    def close(self) -> None:
        if self._owned and self._file is not None:
            self._file.close()


class StreamDecoder:
    """Parses a stream's header chunks; decodes frames on demand, from any segment."""

    def __init__(self, source) -> None:
        self._source = _Source(source)
        entries = self._source.entries
        by_type: dict[bytes, list] = {}
        for entry in entries:
            if entry[0] not in KNOWN_CHUNKS:
                if entry[1] & container.FLAG_REQUIRED:
                    raise UnsupportedVersionError(f"stream needs chunk type {entry[0]!r}, unknown to this decoder")
                self._source.payload(entry)  # skipped, but its CRC must match too (spec section 2)
            by_type.setdefault(entry[0], []).append(entry)
        for ctype in (b"HEAD", b"CONN", b"PRED", b"FIDX"):
            if len(by_type.get(ctype, [])) != 1:
                raise CorruptStreamError(f"stream must hold exactly one {ctype.decode()} chunk")
        for ctype in (b"TOOL", b"META"):
            if len(by_type.get(ctype, [])) > 1:
                raise CorruptStreamError(f"stream holds more than one {ctype.decode()} chunk")
        self.version = self._source.version
        self.header = _read_head(self._source.payload(by_type[b"HEAD"][0]))
        h = self.header
        if h.n_vertices * h.n_frames > MAX_EXPANSION * self._source.size:
            raise LimitExceededError(
                f"stream claims {h.n_frames} frames x {h.n_vertices} vertices, more than its "
                f"{self._source.size} bytes can hold")
        self._conn_payload = bytes(self._source.payload(by_type[b"CONN"][0]))
        if h.n_faces > MAX_EXPANSION * (len(self._conn_payload) + 64):
            raise LimitExceededError(
                f"stream claims {h.n_faces} faces, more than its {len(self._conn_payload)}-byte CONN chunk can hold")
        self.weights = _read_pred(self._source.payload(by_type[b"PRED"][0]), h.n_vertices)
        self.segment_starts = _read_fidx(self._source.payload(by_type[b"FIDX"][0]), h.n_frames)
        #: R of the TOOL chunk (spec 14.1), or None for a stream without one.
        self.references = read_tool(self._source.payload(by_type[b"TOOL"][0])) if b"TOOL" in by_type else None
        self._segments = by_type.get(b"SEGM", [])
        if len(self._segments) != len(self.segment_starts):
            raise CorruptStreamError(
                f"FIDX lists {len(self.segment_starts)} segments but the stream holds {len(self._segments)}")
        for index, entry in enumerate(self._segments):
            start, stop = self._segment_bounds(index)
            if (stop - start) * h.n_vertices > MAX_EXPANSION * (entry[3] + 64):
                raise LimitExceededError(
                    f"SEGM chunk {index}: {stop - start} frames x {h.n_vertices} vertices cannot fit in "
                    f"{entry[3]} bytes")
        self.name, self.submeshes = "", ()
        if b"META" in by_type:
            self.name, self.submeshes = _read_meta(self._source.payload(by_type[b"META"][0]), h.n_vertices,
                                                   h.n_faces)

    def close(self) -> None:
        self._source.close()

    @cached_property
    def connectivity(self) -> Connectivity:
        """Decoded faces and coding order (decoded on first use)."""
        h = self.header
        return decode_connectivity(self._conn_payload, h.n_vertices, h.n_faces)

    @cached_property
    def topology(self) -> Topology:
        return build_topology(self.connectivity.faces, self.connectivity.order)

    @cached_property
    def _w_flat(self) -> np.ndarray:
        return self.weights.per_neighbour(self.topology)

    def verify_checksums(self) -> None:
        """Check every chunk's CRC-32 (the payloads read so far were checked already)."""
        for entry in self._source.entries:
            self._source.payload(entry)

    def _segment_bounds(self, index: int) -> tuple[int, int]:
        stop = self.segment_starts[index + 1] if index + 1 < len(self.segment_starts) else self.header.n_frames
        return self.segment_starts[index], stop

    def segment_modes(self, index: int) -> list[FrameMode]:
        """How each inter frame of segment ``index`` is predicted."""
        return self._open_segment(index)[1]

    def _open_segment(self, index: int) -> tuple[ByteReader, list[FrameMode]]:
        """The reader positioned at a segment's range-coded data, and its frame modes."""
        start, stop = self._segment_bounds(index)
        payload = self._source.payload(self._segments[index])
        r = ByteReader(payload, f"SEGM chunk {index}")
        if r.varuint(self.header.n_frames, "segment start") != start:
            raise CorruptStreamError(f"SEGM chunk {index}: start frame disagrees with FIDX")
        if r.varuint(self.header.n_frames, "segment length") != stop - start:
            raise CorruptStreamError(f"SEGM chunk {index}: frame count disagrees with FIDX")
        return r, read_frame_modes(r, stop - start - 1, self.references, f"SEGM chunk {index}")

    def iter_grid_frames(self, start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
        """Integer grid coordinates (V, 3) int64 of frames start..stop-1, in input vertex order."""
        order = self.connectivity.order
        for q_rank in self._iter_rank_frames(start, stop):
            out = np.empty_like(q_rank)
            out[order] = q_rank
            yield out

    def _iter_rank_frames(self, start: int, stop: int | None) -> Iterator[np.ndarray]:
        """Grid coordinates of frames start..stop-1 in rank (decoding) order; each array
        is the decoder's working state, valid until the next one is produced."""
        n_frames = self.header.n_frames
        stop = n_frames if stop is None else stop
        if not 0 <= start <= stop <= n_frames:
            raise ValueError(f"frame range {start}..{stop} outside 0..{n_frames}")
        topo = self.topology
        first = int(np.searchsorted(self.segment_starts, start, side="right")) - 1
        for index in range(max(first, 0), len(self.segment_starts)):
            seg_start, seg_stop = self._segment_bounds(index)
            if seg_start >= stop:
                return
            reader, modes = self._open_segment(index)
            dec = BitDecoder(np.frombuffer(bytes(reader.rest()), dtype=np.uint8))
            model = ResidualModel()
            zeros = np.zeros((self.header.n_vertices, 3), dtype=np.int64)
            residuals = decode_residuals(dec, model, INTRA, topo.nbr_indptr, topo.nbr_indices, zeros)
            q_rank = intra_reconstruct(residuals, topo)
            errors, prev_r = zeros, zeros
            history = [q_rank]  # the last R decoded frames of the segment, newest first
            for t in range(seg_start, seg_stop):
                if t > seg_start:
                    mode = modes[t - seg_start - 1]
                    residuals = decode_residuals(dec, model, INTER, topo.nbr_indptr, topo.nbr_indices, prev_r)
                    q_rank, errors = inter_reconstruct(residuals, mode.error_mode, base_frame(mode, history),
                                                       errors, topo, self._w_flat)
                    history = [q_rank, *history[:(self.references or 1) - 1]]
                    prev_r = residuals
                if t >= start:
                    if t >= stop:
                        return
                    yield q_rank
            dec.check()

    def iter_frames(self, start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
        """Decoded float32 positions (V, 3) of frames start..stop-1."""
        for q_rank in self._iter_rank_frames(start, stop):
            out = np.empty(q_rank.shape, dtype=np.float32)
            self.header.grid.dequantize_scatter(q_rank, self.connectivity.order, out)
            yield out

    def sequence(self) -> MeshSequence:
        """All frames.  The output array is allocated only after the connectivity and every
        segment's header have been read, so frames the stream only claims cost no memory."""
        h = self.header
        faces = self.connectivity.faces
        for index in range(len(self.segment_starts)):
            self._open_segment(index)
        positions = np.empty((h.n_frames, h.n_vertices, 3), dtype=np.float32)
        for t, q_rank in enumerate(self._iter_rank_frames(0, None)):
            h.grid.dequantize_scatter(q_rank, self.connectivity.order, positions[t])
        return MeshSequence(positions, faces, fps=h.fps, times=h.times, name=self.name,
                            submeshes=self.submeshes)


def decode(data: bytes) -> MeshSequence:
    """Decompress a whole meshseq stream."""
    decoder = StreamDecoder(data)
    return decoder.sequence()


def iter_frames(source, start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
    """Frames of a stream (bytes, a path or a binary file), decoded one at a time."""
    decoder = StreamDecoder(source)
    try:
        yield from decoder.iter_frames(start, stop)
    finally:
        decoder.close()


def inspect(data: bytes) -> dict:
    """Header fields, chunk sizes, bpvf and error-prediction modes of a stream.

    Every chunk's checksum is verified; the connectivity and geometry are not decoded.
    """
    decoder = StreamDecoder(data)
    decoder.verify_checksums()
    h = decoder.header
    modes = {name: 0 for name in MODE_NAMES}
    bases = {name: 0 for name in BASE_NAMES}
    for i in range(len(decoder.segment_starts)):
        for mode in decoder.segment_modes(i):
            modes[MODE_NAMES[mode.error_mode]] += 1
            bases[BASE_NAMES[mode.base]] += 1
    return {
        "version": f"{decoder.version[0]}.{decoder.version[1]}",
        "frames": h.n_frames, "vertices": h.n_vertices, "faces": h.n_faces,
        "bits": h.grid.bits, "step": h.grid.step, "origin": list(h.grid.origin),
        "keyframe_interval": h.keyframe_interval, "segments": len(decoder.segment_starts),
        "file_bytes": len(data), "bpvf": 8 * len(data) / (h.n_vertices * h.n_frames),
        "fps": h.fps, "name": decoder.name,
        "submeshes": [sub.__dict__ for sub in decoder.submeshes],
        "chunks": [{"type": e[0].decode("ascii", "replace"), "offset": e[2], "length": e[3],
                    "required": bool(e[1] & container.FLAG_REQUIRED)} for e in decoder._source.entries],
        "modes": modes, "bases": bases, "references": decoder.references,
    }


def read(path: str | os.PathLike) -> MeshSequence:
    """Decode a ``.msq`` file."""
    return decode(Path(path).read_bytes())


def write(path: str | os.PathLike, seq: MeshSequence, options: EncodeOptions | None = None,
          progress: Progress | None = None) -> int:
    """Encode ``seq`` into ``path`` atomically (no partial file on failure); returns its size."""
    data = encode(seq, options, progress)
    write_atomically(path, data)
    return len(data)


