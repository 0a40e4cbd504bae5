"""``python -m meshseq_conformance``: run the conformance suite (see ``conformance/runner.py``)."""

import sys

from .runner import main

sys.exit(main())
