"""meshseq: compression of animated triangle-mesh sequences.

The public API is small and symmetric: ``encode(seq, options) -> bytes`` and
``decode(source)`` (bytes, a path or a binary file); ``write(path, seq, options)`` and
``read(path)`` for ``.msq`` files; ``iter_frames(source, start, stop)`` and the
``StreamDecoder`` context manager for streaming (and seeking) decode; ``inspect`` for a
stream's header and chunk sizes.  Any other file format is ``meshseq_converters`` (and
``meshseq``): ``load(path, **options)`` / ``save(seq, path, **options)``, the ``.msq``
stream among them.  Every deliberate failure is a ``MeshseqError``.

The errors are imported with the package; everything else on first use (PEP 562), so
that importing the package, or one light module of it, costs no numpy.
"""

from .errors import (CorruptStreamError, EncodingError, InputFormatError, InvalidOptionsError, InvalidSequenceError,
                     LimitExceededError, MeshseqError, NotAStreamError, StreamError, UnavailableError,
                     UnsupportedVersionError)

__version__ = "0.1.0"
SPEC_VERSION = "1.2"

_LAZY = {
    "MeshSequence": "model", "SubMesh": "model", "EncodeOptions": "options",
    "encode": "encoder", "write": "encoder",
    "decode": "decoder", "iter_frames": "decoder", "read": "decoder", "inspect": "stream", "StreamDecoder": "decoder",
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
