"""USD through meshseq: export, validation, read-back and size against ``.msq``.

For every input (default: samba and the moving glTF samples): the sequence is written
as ``.usdc`` and ``.usda``, each file is checked with USD's own validators
(``UsdValidation``, every registered validator) and read back with the USD reader; the
read-back must equal the sequence exactly.  Printed per input: frames x vertices, the
``.usdc`` / ``.usda`` / 12-bit ``.msq`` sizes, the time to write and read the ``.usdc``
as a multiple of the time to read the input, and the validator's error count.

    python3 -m bench.usd [--sequence PATH ...] [--bits 12]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import meshseq_converters
import meshseq_format as ms
from meshseq_converters import usd

from .rd import PROJECT_ROOT, SAMBA

GLTF_SAMPLES = sorted((PROJECT_ROOT.parent / "shared" / "data" / "gltf").glob("*/*.gl[bt]*"))


def _validator_errors(path: Path) -> int:
    from pxr import Usd, UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    return len(UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path))))


def measure(source: Path, bits: int, folder: Path) -> dict:
    """One input's row."""
    start = time.perf_counter()
    seq = meshseq_converters.load(source)
    read_input = time.perf_counter() - start
    row = {"name": seq.name, "frames": seq.n_frames, "vertices": seq.n_vertices}
    for suffix in (".usdc", ".usda"):
        path = folder / f"{source.stem}{suffix}"
        start = time.perf_counter()
        usd.save(seq, path)
        written = time.perf_counter() - start
        start = time.perf_counter()
        back = usd.load(path)
        read = time.perf_counter() - start
        exact = np.array_equal(back.positions, seq.positions) and np.array_equal(back.faces, seq.faces)
        row[suffix] = {"bytes": path.stat().st_size, "write_s": written, "read_s": read,
                       "exact": bool(exact), "validator_errors": _validator_errors(path)}
    row["msq_bytes"] = len(ms.encode(seq, ms.EncodeOptions(bits=bits)))
    row["read_input_s"] = read_input
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", nargs="+", metavar="PATH", type=Path,
                        default=[SAMBA, *GLTF_SAMPLES])
    parser.add_argument("--bits", type=int, default=12)
    args = parser.parse_args(argv)
    missing = [str(p) for p in args.sequence if not p.exists()]
    if missing:
        print(f"bench.usd: missing input(s): {', '.join(missing)}", file=sys.stderr)
        return 1 if os.environ.get("CI", "").lower() == "true" else 0
    print(f"{'input':22} {'T x V':>12} {'.usdc B':>11} {'.usda B':>11} {'.msq B':>9} {'usdc/msq':>9} "
          f"{'write s':>8} {'read s':>7} {'input s':>8} exact errors")
    with tempfile.TemporaryDirectory() as tmp:
        for source in args.sequence:
            try:
                row = measure(source, args.bits, Path(tmp))
            except ms.MeshseqError as err:
                print(f"{source.stem:22} skipped: {err}")
                continue
            c, a = row[".usdc"], row[".usda"]
            print(f"{row['name']:22} {row['frames']:>5} x {row['vertices']:<6}{c['bytes']:>11,} {a['bytes']:>11,} "
                  f"{row['msq_bytes']:>9,} {c['bytes'] / row['msq_bytes']:>8.1f}x {c['write_s']:>8.2f} "
                  f"{c['read_s']:>7.2f} {row['read_input_s']:>8.2f} {c['exact'] and a['exact']!s:>5} "
                  f"{c['validator_errors'] + a['validator_errors']:>6}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
