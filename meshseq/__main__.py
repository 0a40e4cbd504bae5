"""``python -m meshseq``: the ``meshseq`` command line."""

from .entry import main

raise SystemExit(main())
