"""The reference decoder as an external command: ``python -m meshseq_conformance.external_reference IN OUT``.

Writes the canonical layout (``conformance/canonical.py``) of IN's decoding to OUT and
exits 0, or prints one line ``reference: error: KIND: message`` and exits 1.  An example
of what ``python -m meshseq_conformance --decoder "COMMAND {in} {out}"`` runs.
"""

import sys
from pathlib import Path

from .canonical import from_reference
from .reference import ReferenceDecodeError, decode


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m meshseq_conformance.external_reference IN.msq OUT", file=sys.stderr)
        return 2
    source, target = (Path(a) for a in argv)
    try:
        result = decode(source.read_bytes())
    except ReferenceDecodeError as exc:
        print(f"reference: error: {exc.kind}: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"reference: error: {exc}", file=sys.stderr)
        return 1
    target.write_bytes(from_reference(result).to_bytes())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
