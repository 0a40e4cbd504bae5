"""``python -m meshseq``: the ``meshseq`` command line."""

from .cli import main

raise SystemExit(main())
