"""The decoder of whole streams (normative): chunks in, frames out.

``StreamDecoder`` opens a stream (bytes, a path or a binary file) as a
``stream.StreamIndex`` (container and header chunks checked against the limits before
anything they announce is allocated), reads the weight table, and decodes frames on
demand from any segment; ``decode``, ``iter_frames`` and ``read`` are built on it.  It
applies what the stream says, sharing every stage (connectivity, topology, intra and
inter reconstruction, residuals, range coder) with the encoder.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from functools import cached_property
from typing import BinaryIO

import numpy as np

from .bytesio import read_file
from .connectivity import Connectivity, decode_connectivity
from .errors import InvalidOptionsError, LimitExceededError
from .limits import DEFAULT_LIMITS, VERTEX_FRAME_BYTES, Limits
from .inter import WeightTable, inter_reconstruct
from .intra import intra_reconstruct
from .model import MeshSequence
from .rangecoder import BitDecoder
from .residuals import ADAPTIVE, INTER, INTRA, TABLE_BYTES, ResidualModel, decode_residuals
from .shapes import Shapes, decode_shapes
from .stream import StreamIndex
from .rotation import RingRotations
from .temporal import LOWRANK, base_frame
from .topology import Topology, build_topology, parallelogram_budget, parallelogram_work

#: The decoder's working memory, bounded above (measured: samba, 9,971 vertices and
#: 19,938 faces, peaks at 1,116 bytes per vertex), plus two copies of the stream.
WORKING_BYTES_PER_VERTEX = 768
WORKING_BYTES_PER_FACE = 256
#: One more frame of int64 grid coordinates held for each reference beyond the first.
HISTORY_BYTES_PER_VERTEX = 24
#: Section 16's residual history of a vertex: H and G, three int64 each.
RESIDUAL_HISTORY_BYTES_PER_VERTEX = 48


class StreamDecoder(StreamIndex):
    """A stream's header chunks (``StreamIndex``) and weight table; decodes frames on
    demand, from any segment.

    limits: the resource policy (``meshseq_format.limits``): the working memory (linear
    in the vertices and faces) and, for ``sequence()``, the frames it returns, may take
    ``limits.decode_budget(stream size)`` bytes; beyond, ``LimitExceededError`` is raised
    before anything is allocated for them.
    """

    @cached_property
    def weights(self) -> WeightTable:
        """The first-stage weight table (PRED)."""
        return WeightTable.from_lists(*self._weight_lists)

    def __enter__(self) -> StreamDecoder:   # (typed: the base's returns a StreamIndex)
        return self

    def memory_needed(self, frames: int = 0) -> int:
        """Bytes the decoder allocates at most: its working memory (with the R reference
        frames a 1.1 stream keeps, 24 bytes per vertex each, section 16's residual
        history, 48, and two segments' probability tables: a segment's and the previous
        one's until it is freed) and ``frames`` decoded frames."""
        h = self.header
        history = HISTORY_BYTES_PER_VERTEX * max((self.references or 1) - 1, 0) * h.n_vertices
        if self.residual_coding == ADAPTIVE:
            history += RESIDUAL_HISTORY_BYTES_PER_VERTEX * h.n_vertices
        history += 2 * TABLE_BYTES[self.residual_coding]
        if self.shape_header is not None:   # the mean and K shapes, int64 by rank
            history += HISTORY_BYTES_PER_VERTEX * (self.shape_header.shape_count + 1) * h.n_vertices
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
    def shapes(self) -> Shapes | None:
        """The SHAP chunk's mean and shapes (decoded on first use), or None."""
        if self.shape_header is None:
            return None
        self._check_memory(0, "")
        return decode_shapes(self.shape_header, self._shape_coded, self.topology)

    @cached_property
    def _w_flat(self) -> np.ndarray:
        return self.weights.per_neighbour(self.topology)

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
        topo, shapes = self.topology, self.shapes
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
                    low_rank = shapes.base(t) if mode.base == LOWRANK else None
                    rotations = RingRotations(history[1], history[0], topo) if mode.first_stage else None
                    q_rank, errors = inter_reconstruct(residuals, mode.error_mode, base_frame(mode, history, low_rank),
                                                       errors, topo, self._w_flat, rotations, mode.first_stage)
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


def read(path: str | os.PathLike, limits: Limits | None = None) -> MeshSequence:
    """Decode a ``.msq`` file, a regular file of at most ``limits.max_input_bytes``
    (``limits`` as for ``decode``)."""
    return decode(read_file(path, (limits or DEFAULT_LIMITS).max_input_bytes), limits)
