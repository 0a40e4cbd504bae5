"""Regenerate the encoder golden stream: ``python -m tests.make_golden`` (on purpose only).

The golden stream pins the encoder's output; change it only together with a spec
version bump, and keep the earlier version's file so old streams keep decoding.
"""

import meshseq_format as ms

from .test_codec import GOLDEN, GOLDEN_OPTIONS, golden_input

if __name__ == "__main__":
    GOLDEN.write_bytes(ms.encode(golden_input(), GOLDEN_OPTIONS))
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size} bytes)")
