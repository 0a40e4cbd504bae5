"""A reference decoder for meshseq 1.0, written from ``spec/meshseq.md`` alone.

Plain Python on integers, one function per process of the spec (the section is named
in each docstring), no code shared with ``meshseq_format``.  Slow by design.

    result = conformance.reference.decode(data)
    result["faces"]         # list of (a, b, c) vertex indices, output order
    result["grid_frames"]   # per frame: list of (x, y, z) ints, index order
    result["float_frames"]  # per frame: list of (x, y, z) numpy.float32, index order

Every error is a ``ReferenceDecodeError`` (``.kind``: "not-a-stream", "unsupported",
"corrupt" or "limit").
"""

from .decoder import decode
from .errors import ReferenceDecodeError

__all__ = ["decode", "ReferenceDecodeError"]
