"""The decoder of whole streams (normative): chunks in, frames out.

``StreamDecoder`` opens a stream (bytes, a path or a binary file), checks its container
and header chunks against the limits before allocating anything they announce, and
decodes frames on demand from any segment; ``decode``, ``iter_frames``, ``read`` and
``inspect`` are built on it.  It applies what the stream says, sharing every stage
(connectivity, topology, intra and inter reconstruction, residuals, range coder) with
the encoder.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from functools import cached_property
from typing import BinaryIO

import numpy as np

from . import container, syntax
from .bytesio import ByteReader, read_file
from .connectivity import Connectivity, decode_connectivity
from .errors import CorruptStreamError, InvalidOptionsError, LimitExceededError, UnsupportedVersionError
from .limits import DEFAULT_LIMITS, VERTEX_FRAME_BYTES, Limits
from .inter import MODE_NAMES, inter_reconstruct
from .intra import intra_reconstruct
from .model import MeshSequence
from .rangecoder import BitDecoder
from .residuals import ADAPTIVE, INTER, INTRA, RESIDUAL_CODING_NAMES, SECTION_8, ResidualModel, decode_residuals
from .temporal import BASE_NAMES, FrameMode, base_frame, read_tool
from .topology import Topology, build_topology, parallelogram_budget, parallelogram_work

#: The decoder's working memory, bounded above (measured: samba, 9,971 vertices and
#: 19,938 faces, peaks at 1,116 bytes per vertex), plus two copies of the stream.
WORKING_BYTES_PER_VERTEX = 768
WORKING_BYTES_PER_FACE = 256
#: One more frame of int64 grid coordinates held for each reference beyond the first.
HISTORY_BYTES_PER_VERTEX = 24
#: Section 16's residual history of a vertex: H and G, three int64 each.
RESIDUAL_HISTORY_BYTES_PER_VERTEX = 48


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

    def payload(self, entry: container.TableEntry) -> memoryview:
        if self._file is None:
            data = self._data[entry.offset:entry.offset + entry.length]
        else:
            self._file.seek(entry.offset)
            data = memoryview(self._file.read(entry.length))
        return container.checked_payload(entry, data)

    def close(self) -> None:
        if self._owned and self._file is not None:
            self._file.close()


class StreamDecoder:
    """Parses a stream's header chunks; decodes frames on demand, from any segment.

    limits: the resource policy (``meshseq_format.limits``): the working memory (linear
    in the vertices and faces) and, for ``sequence()``, the frames it returns, may take
    ``limits.decode_budget(stream size)`` bytes; beyond, ``LimitExceededError`` is raised
    before anything is allocated for them.
    """

    def __init__(self, source, limits: Limits | None = None) -> None:
        self.limits = limits or DEFAULT_LIMITS
        self._source = _Source(source)
        entries = self._source.entries
        by_type: dict[bytes, list] = {}
        for entry in entries:
            if entry.type not in syntax.KNOWN_CHUNKS:
                if entry.required:
                    raise UnsupportedVersionError(f"stream needs chunk type {container.chunk_name(entry.type)}, "
                                                  f"unknown to this decoder")
                self._source.payload(entry)  # skipped, but its CRC must match too (spec section 2)
            by_type.setdefault(entry.type, []).append(entry)
        for ctype in (b"HEAD", b"CONN", b"PRED", b"FIDX"):
            if len(by_type.get(ctype, [])) != 1:
                raise CorruptStreamError(f"stream must hold exactly one {ctype.decode()} chunk")
        for ctype in (b"TOOL", b"RESC", b"META"):
            if len(by_type.get(ctype, [])) > 1:
                raise CorruptStreamError(f"stream holds more than one {ctype.decode()} chunk")
        self.version = self._source.version
        self.header = syntax.read_head(self._source.payload(by_type[b"HEAD"][0]))
        h = self.header
        if h.n_vertices * h.n_frames > syntax.MAX_EXPANSION * self._source.size:
            raise LimitExceededError(
                f"stream claims {h.n_frames} frames x {h.n_vertices} vertices, more than its "
                f"{self._source.size} bytes can hold")
        self._conn_payload = bytes(self._source.payload(by_type[b"CONN"][0]))
        if h.n_faces > syntax.MAX_EXPANSION * (len(self._conn_payload) + 64):
            raise LimitExceededError(
                f"stream claims {h.n_faces} faces, more than its {len(self._conn_payload)}-byte CONN chunk can hold")
        self.weights = syntax.read_pred(self._source.payload(by_type[b"PRED"][0]), h.n_vertices)
        self.segment_starts = syntax.read_fidx(self._source.payload(by_type[b"FIDX"][0]), h.n_frames)
        #: R of the TOOL chunk (spec 14.1), or None for a stream without one.
        self.references = read_tool(self._source.payload(by_type[b"TOOL"][0])) if b"TOOL" in by_type else None
        #: How the residuals are coded: SECTION_8, or ADAPTIVE with a RESC chunk (spec 16).
        self.residual_coding = SECTION_8
        if b"RESC" in by_type:
            syntax.read_resc(self._source.payload(by_type[b"RESC"][0]))
            self.residual_coding = ADAPTIVE
        self._segments = by_type.get(b"SEGM", [])
        if len(self._segments) != len(self.segment_starts):
            raise CorruptStreamError(
                f"FIDX lists {len(self.segment_starts)} segments but the stream holds {len(self._segments)}")
        for index, entry in enumerate(self._segments):
            start, stop = self._segment_bounds(index)
            if (stop - start) * h.n_vertices > syntax.MAX_EXPANSION * (entry.length + 64):
                raise LimitExceededError(
                    f"SEGM chunk {index}: {stop - start} frames x {h.n_vertices} vertices cannot fit in "
                    f"{entry.length} bytes")
        self.name, self.submeshes = "", ()
        if b"META" in by_type:
            self.name, self.submeshes = syntax.read_meta(self._source.payload(by_type[b"META"][0]), h.n_vertices,
                                                   h.n_faces)

    def close(self) -> None:
        """Close the file it opened (nothing for bytes or a file object it was given)."""
        self._source.close()

    def __enter__(self) -> StreamDecoder:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def chunks(self) -> list[container.TableEntry]:
        """The stream's chunk table, in file order."""
        return list(self._source.entries)

    def memory_needed(self, frames: int = 0) -> int:
        """Bytes the decoder allocates at most: its working memory (with the R reference
        frames a 1.1 stream keeps, 24 bytes per vertex each, and section 16's residual
        history, 48) and ``frames`` decoded frames."""
        h = self.header
        history = HISTORY_BYTES_PER_VERTEX * max((self.references or 1) - 1, 0) * h.n_vertices
        if self.residual_coding == ADAPTIVE:
            history += RESIDUAL_HISTORY_BYTES_PER_VERTEX * h.n_vertices
        return (WORKING_BYTES_PER_VERTEX * h.n_vertices + WORKING_BYTES_PER_FACE * h.n_faces + history
                + 2 * self._source.size + VERTEX_FRAME_BYTES * frames * h.n_vertices)

    def _check_memory(self, frames: int, advice: str) -> None:
        need, budget = self.memory_needed(frames), self.limits.decode_budget(self._source.size)
        if need > budget:
            h = self.header
            raise LimitExceededError(
                f"decoding {frames or 'any'} frame(s) of {h.n_vertices:,} vertices and {h.n_faces:,} faces takes "
                f"about {need / (1 << 20):,.0f} MiB, more than this {self._source.size:,}-byte stream may ask "
                f"({budget / (1 << 20):,.0f} MiB: the larger of Limits.max_sequence_bytes and "
                f"{self.limits.decode_expansion} x its size){advice}")

    @cached_property
    def connectivity(self) -> Connectivity:
        """Decoded faces and coding order (decoded on first use)."""
        h = self.header
        self._check_memory(0, "")
        return decode_connectivity(self._conn_payload, h.n_vertices, h.n_faces)

    @cached_property
    def topology(self) -> Topology:
        h, faces = self.header, self.connectivity.faces
        work, budget = parallelogram_work(faces), parallelogram_budget(h.n_vertices, h.n_faces)
        if work > budget:
            raise LimitExceededError(f"faces share edges too often: parallelogram work {work} exceeds {budget}")
        return build_topology(faces, self.connectivity.order)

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
        return syntax.read_segment(self._source.payload(self._segments[index]), index, start, stop,
                                   self.header.n_frames, self.references)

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
            raise InvalidOptionsError(f"frame range {start}..{stop} outside 0..{n_frames} (the stream has "
                                      f"{n_frames} frames)")
        topo = self.topology
        first = int(np.searchsorted(self.segment_starts, start, side="right")) - 1
        for index in range(max(first, 0), len(self.segment_starts)):
            seg_start, seg_stop = self._segment_bounds(index)
            if seg_start >= stop:
                return
            reader, modes = self._open_segment(index)
            dec = BitDecoder(np.frombuffer(bytes(reader.rest()), dtype=np.uint8))
            model = ResidualModel(self.residual_coding)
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
        self._check_memory(h.n_frames, "; iter_frames() decodes one frame at a time, its memory bounded "
                                       "by one key interval's state, or raise the limits")
        faces = self.connectivity.faces
        for index in range(len(self.segment_starts)):
            self._open_segment(index)
        positions = np.empty((h.n_frames, h.n_vertices, 3), dtype=np.float32)
        for t, q_rank in enumerate(self._iter_rank_frames(0, None)):
            h.grid.dequantize_scatter(q_rank, self.connectivity.order, positions[t])
        return MeshSequence(positions, faces, fps=h.fps, times=h.times, name=self.name,
                            submeshes=self.submeshes)


def decode(source: bytes | bytearray | memoryview | str | os.PathLike | BinaryIO,
           limits: Limits | None = None) -> MeshSequence:
    """Decompress a whole meshseq stream: bytes, a path or a binary file (the sources
    ``iter_frames`` and ``StreamDecoder`` take).  It may allocate
    ``limits.decode_budget(stream size)`` bytes (default: the larger of 1 GiB and 256 x
    its size); a stream that needs more raises ``LimitExceededError`` before the frames
    are allocated (``iter_frames`` decodes one frame at a time)."""
    with StreamDecoder(source, limits) as decoder:
        return decoder.sequence()


def iter_frames(source, start: int = 0, stop: int | None = None,
                limits: Limits | None = None) -> Iterator[np.ndarray]:
    """Frames of a stream (bytes, a path or a binary file), decoded one at a time."""
    with StreamDecoder(source, limits) as decoder:
        yield from decoder.iter_frames(start, stop)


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
        "chunks": [{"type": e.type.decode("ascii", "replace"), "offset": e.offset, "length": e.length,
                    "required": e.required} for e in decoder.chunks],
        "modes": modes, "bases": bases, "references": decoder.references,
        "residual_coding": RESIDUAL_CODING_NAMES[decoder.residual_coding],
    }


def read(path: str | os.PathLike, limits: Limits | None = None) -> MeshSequence:
    """Decode a ``.msq`` file, a regular file of at most ``limits.max_input_bytes``
    (``limits`` as for ``decode``)."""
    return decode(read_file(path, (limits or DEFAULT_LIMITS).max_input_bytes), limits)
