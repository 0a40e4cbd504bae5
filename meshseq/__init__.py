"""meshseq: the applications of the format (``meshseq_format``) and the converters
(``meshseq_converters``): the ``meshseq`` command line (``cli``), previews
(``preview``), the interactive viewer (``viewer``) and the demo sequence (``demo``).

``meshseq.load(path, **options)`` and ``meshseq.save(seq, path, **options)`` read and
write every format the project knows (``meshseq_converters.load`` / ``save``); they
are imported on first use, so that ``import meshseq`` (and ``meshseq --help``) stays
quick.
"""

from __future__ import annotations

__all__ = ["load", "save", "__version__", "SPEC_VERSION"]


def __getattr__(name: str):
    # everything imported on first use: the console script (meshseq.entry) must start
    # before numpy and numba load, to report an interrupt meanwhile in one line
    if name in ("load", "save"):
        import meshseq_converters

        return getattr(meshseq_converters, name)
    if name in ("__version__", "SPEC_VERSION"):
        import meshseq_format

        return getattr(meshseq_format, name)
    raise AttributeError(f"module 'meshseq' has no attribute {name!r}")
