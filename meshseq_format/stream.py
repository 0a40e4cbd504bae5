"""A stream's container and header chunks, read and checked without decoding anything.

``StreamIndex`` opens a stream (bytes, a path or a binary file), checks its container
and header chunks against the limits before anything they announce is allocated, and
says what the stream holds: header, segments, each inter frame's mode, name and
sub-meshes.  ``StreamDecoder`` (``decoder``) builds on it to decode frames;
``inspect`` describes a stream.  Nothing here imports numpy, so that ``meshseq info``
starts quickly.
"""

from __future__ import annotations

import os
from typing import BinaryIO

from . import container, syntax
from .bytesio import ByteReader
from .errors import CorruptStreamError, LimitExceededError, UnsupportedVersionError
from .limits import DEFAULT_LIMITS, Limits
from .temporal import BASE_NAMES, FIRST_STAGE_NAMES, MODE_NAMES, FrameMode, read_tool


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


class StreamIndex:
    """A stream's header chunks, read and checked; its frames are not decoded.

    limits: the resource policy (``meshseq_format.limits``); the header's claims are
    checked against the stream's size before anything is allocated for them.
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
        for ctype in (b"TOOL", b"RESC", b"SHAP", b"ROTN", b"META"):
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
        self._weight_lists = syntax.read_pred(self._source.payload(by_type[b"PRED"][0]), h.n_vertices)
        self.segment_starts = syntax.read_fidx(self._source.payload(by_type[b"FIDX"][0]), h.n_frames)
        #: R of the TOOL chunk (spec 14.1), or None for a stream without one.
        self.references = read_tool(self._source.payload(by_type[b"TOOL"][0])) if b"TOOL" in by_type else None
        #: How the residuals are coded: syntax.SECTION_8, or syntax.ADAPTIVE with a RESC chunk (spec 16).
        self.residual_coding = syntax.SECTION_8
        if b"RESC" in by_type:
            syntax.read_resc(self._source.payload(by_type[b"RESC"][0]))
            self.residual_coding = syntax.ADAPTIVE
        #: The SHAP chunk's fields (spec 17.1), or None for a stream without one.
        self.shape_header, self._shape_coded = None, memoryview(b"")
        if b"SHAP" in by_type:
            entry = by_type[b"SHAP"][0]
            self.shape_header, self._shape_coded = syntax.read_shape_header(self._source.payload(entry), h.n_frames)
            fields = self.shape_header.shape_count + 1
            if h.n_vertices * fields > syntax.MAX_EXPANSION * (entry.length + 64):
                raise LimitExceededError(f"SHAP chunk: {fields} shapes of {h.n_vertices} vertices cannot fit in "
                                         f"{entry.length} bytes")
        #: Whether the stream holds ROTN: its frames may use the rotation first stage (spec 15).
        self.rotation = b"ROTN" in by_type
        if self.rotation:
            if self.references is None:
                raise CorruptStreamError("stream holds a ROTN chunk but no TOOL chunk")
            if len(self._source.payload(by_type[b"ROTN"][0])):
                raise CorruptStreamError("ROTN chunk: payload must be empty")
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

    def __enter__(self) -> StreamIndex:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    @property
    def chunks(self) -> list[container.TableEntry]:
        """The stream's chunk table, in file order."""
        return list(self._source.entries)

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
                                   self.header.n_frames, self.references, self.shape_header is not None,
                                   self.rotation)



def inspect(data: bytes) -> dict:
    """Header fields, chunk sizes, bpvf and error-prediction modes of a stream.

    Every chunk's checksum is verified; the connectivity and geometry are not decoded.
    """
    with StreamIndex(data) as decoder:
        decoder.verify_checksums()
        h = decoder.header
        modes_of = [decoder.segment_modes(i) for i in range(len(decoder.segment_starts))]
    modes = {name: 0 for name in MODE_NAMES}
    bases = {name: 0 for name in BASE_NAMES}
    first_stages = {name: 0 for name in FIRST_STAGE_NAMES}
    for segment in modes_of:
        for mode in segment:
            modes[MODE_NAMES[mode.error_mode]] += 1
            bases[BASE_NAMES[mode.base]] += 1
            first_stages[FIRST_STAGE_NAMES[mode.first_stage]] += 1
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
        "modes": modes, "bases": bases, "first_stages": first_stages, "references": decoder.references,
        "residual_coding": syntax.RESIDUAL_CODING_NAMES[decoder.residual_coding],
    }
