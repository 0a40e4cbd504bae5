"""``python -m meshseq_format``: the ``meshseq`` command line."""

from .cli import main

raise SystemExit(main())
