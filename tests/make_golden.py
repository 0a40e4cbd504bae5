"""Regenerate the encoder golden streams: ``python -m tests.make_golden`` (on purpose only).

The golden stream pins the encoder's output; change it only together with a spec
version bump, and keep the earlier version's file so old streams keep decoding.
"""

import meshseq_format as ms

from .test_codec import (GOLDEN, GOLDEN_1_1, GOLDEN_1_1_OPTIONS, GOLDEN_1_2, GOLDEN_1_2_ADAPTIVE,
                         GOLDEN_1_2_ADAPTIVE_OPTIONS, GOLDEN_1_2_OPTIONS, GOLDEN_1_2_TURNING,
                         GOLDEN_1_2_TURNING_OPTIONS, GOLDEN_OPTIONS, golden_input, golden_input_1_1, golden_input_1_2,
                         golden_input_1_2_turning)

if __name__ == "__main__":
    for path, seq, options in ((GOLDEN, golden_input(), GOLDEN_OPTIONS),
                               (GOLDEN_1_1, golden_input_1_1(), GOLDEN_1_1_OPTIONS),
                               (GOLDEN_1_2, golden_input_1_1(), GOLDEN_1_2_OPTIONS),
                               (GOLDEN_1_2_ADAPTIVE, golden_input_1_2(), GOLDEN_1_2_ADAPTIVE_OPTIONS),
                               (GOLDEN_1_2_TURNING, golden_input_1_2_turning(), GOLDEN_1_2_TURNING_OPTIONS)):
        path.write_bytes(ms.encode(seq, options))
        print(f"wrote {path} ({path.stat().st_size} bytes)")
