"""The conformance runner's command-line options, shared by ``python -m
meshseq_conformance`` and ``meshseq conformance`` (a module of its own, so that
building the ``meshseq`` parser imports no decoder)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The runner's options (shared by ``python -m meshseq_conformance`` and ``meshseq conformance``)."""
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--decoder", metavar="COMMAND",
                       help='external decoder, e.g. "mydec {in} {out}": exit 0 writing the canonical layout '
                            "(conformance/README.md) to {out}, non-zero for a refused stream with its "
                            "kind as a field of its last stderr line ('mydec: corrupt: ...')")
    which.add_argument("--reference", action="store_true", help="check the spec-literal reference decoder")
    parser.add_argument("--case", nargs="+", metavar="NAME", help="run only these cases")
    parser.add_argument("--ignore-kinds", action="store_true",
                        help="pass a negative case on any refusal, whatever error kind the decoder names")
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
