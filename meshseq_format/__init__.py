"""meshseq: compression of animated triangle-mesh sequences.

The public API is small: ``encode``/``decode`` between a ``MeshSequence`` and bytes,
``iter_frames`` for streaming (and seeking) decode, ``read``/``write`` for files,
``inspect`` for a stream's header and chunk sizes.  Every deliberate failure is a
``MeshseqError``.
"""

from .codec import StreamDecoder, decode, encode, inspect, iter_frames, read, write
from .errors import (CorruptStreamError, EncodingError, InputFormatError, InvalidOptionsError, InvalidSequenceError,
                     LimitExceededError, MeshseqError, NotAStreamError, StreamError, UnavailableError,
                     UnsupportedVersionError)
from .model import MeshSequence, SubMesh
from .options import EncodeOptions

__version__ = "0.1.0"
SPEC_VERSION = "1.0"

__all__ = [
    "MeshSequence", "SubMesh", "EncodeOptions", "encode", "decode", "iter_frames", "read", "write", "inspect",
    "StreamDecoder", "MeshseqError", "InvalidSequenceError", "InvalidOptionsError", "InputFormatError",
    "StreamError", "NotAStreamError", "UnsupportedVersionError", "CorruptStreamError", "LimitExceededError",
    "EncodingError", "UnavailableError",
]
