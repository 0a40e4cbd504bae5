"""meshseq: compression of animated triangle-mesh sequences.

The public API is small: ``encode``/``decode`` between a ``MeshSequence`` and bytes,
``iter_frames`` for streaming (and seeking) decode, ``read``/``write`` for files,
``inspect`` for a stream's header and chunk sizes.  Every deliberate failure is a
``MeshseqError``.

The errors are imported with the package; everything else on first use (PEP 562), so
that importing the package, or one light module of it, costs no numpy.
"""

from .errors import (CorruptStreamError, EncodingError, InputFormatError, InvalidOptionsError, InvalidSequenceError,
                     LimitExceededError, MeshseqError, NotAStreamError, StreamError, UnavailableError,
                     UnsupportedVersionError)

__version__ = "0.1.0"
SPEC_VERSION = "1.0"

_LAZY = {
    "MeshSequence": "model", "SubMesh": "model", "EncodeOptions": "options",
    "encode": "encoder", "write": "encoder",
    "decode": "decoder", "iter_frames": "decoder", "read": "decoder", "inspect": "decoder", "StreamDecoder": "decoder",
}

__all__ = [
    "MeshSequence", "SubMesh", "EncodeOptions", "encode", "decode", "iter_frames", "read", "write", "inspect",
    "StreamDecoder", "MeshseqError", "InvalidSequenceError", "InvalidOptionsError", "InputFormatError",
    "StreamError", "NotAStreamError", "UnsupportedVersionError", "CorruptStreamError", "LimitExceededError",
    "EncodingError", "UnavailableError",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
