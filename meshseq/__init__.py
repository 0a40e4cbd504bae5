"""meshseq: the applications of the format (``meshseq_format``) and the converters
(``meshseq_converters``): the ``meshseq`` command line (``cli``), previews
(``preview``), the interactive viewer (``viewer``) and the demo sequence (``demo``).

``meshseq.load(path, **options)`` and ``meshseq.save(seq, path, **options)`` read and
write every format the project knows (``meshseq_converters.load`` / ``save``); they
are imported on first use, so that ``import meshseq`` (and ``meshseq --help``) stays
quick.
"""

from __future__ import annotations

from meshseq_format import SPEC_VERSION, __version__

__all__ = ["load", "save", "__version__", "SPEC_VERSION"]


def __getattr__(name: str):
    if name in ("load", "save"):
        import meshseq_converters

        return getattr(meshseq_converters, name)
    raise AttributeError(f"module 'meshseq' has no attribute {name!r}")
