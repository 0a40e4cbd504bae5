"""The conformance runner: ``python -m meshseq_conformance`` (also ``meshseq conformance``).

Decodes every case of ``manifest.json`` with one decoder (the built-in one by default,
the reference decoder with ``--reference``, or an external command with ``--decoder``)
and compares with ``case.json``: the canonical hashes for a positive case, the refusal
and its error kind (spec section 12) for a negative one.  Prints a pass/fail table (or
JSON) and exits 1 if any case fails.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from . import decoders
from .arguments import add_arguments
from .canonical import sha256

#: The error kinds of spec section 12.
KINDS = ("not-a-stream", "unsupported", "corrupt", "limit")

ROOT = Path(__file__).resolve().parent
MANIFEST = ROOT / "manifest.json"
CASES = ROOT / "cases"


def load_cases(names: list[str] | None = None) -> list[dict]:
    """The cases of the manifest in level order (only ``names`` if given), with ``path`` set."""
    manifest = json.loads(MANIFEST.read_text(encoding="utf-8"))
    listed = [name for level in manifest["levels"].values() for name in level]
    unknown = sorted(set(names or ()) - set(listed))
    if unknown:
        raise KeyError(f"unknown case(s): {', '.join(unknown)}")
    cases = []
    for name in listed:
        if names and name not in names:
            continue
        case = json.loads((CASES / name / "case.json").read_text(encoding="utf-8"))
        case["path"] = CASES / name / case["stream"]
        cases.append(case)
    return cases


def check_case(case: dict, decode, check_kinds: bool = True) -> dict:
    """Run one case; returns the row of the result table (``passed``, ``detail``, ``seconds``).

    A negative case passes when the stream is refused with the case's error kind (with
    ``check_kinds`` false, when it is refused)."""
    row = {"case": case["name"], "level": case["level"], "expect": case.get("error", "decode")}
    data = case["path"].read_bytes()
    if sha256(data) != case["stream_sha256"]:
        return dict(row, passed=False, detail="stream file does not match its stream_sha256", seconds=0.0)
    start = time.perf_counter()
    outcome = decode(case["path"])
    row["seconds"] = round(time.perf_counter() - start, 4)
    if case["expect"] == "error":
        if outcome.decoded is not None:
            return dict(row, passed=False, detail="decoded a stream that must be refused")
        if outcome.error_kind not in (None, *KINDS):
            return dict(row, passed=False, detail=f"{outcome.error_kind}: {outcome.message}")
        if check_kinds and outcome.error_kind != case["error"]:
            return dict(row, passed=False, detail=f"refused as {outcome.error_kind or 'an unnamed kind'}: "
                                                  f"{outcome.message}")
        return dict(row, passed=True, detail=f"refused: {outcome.message}")
    if outcome.decoded is None:
        return dict(row, passed=False, detail=f"refused ({outcome.error_kind}): {outcome.message}")
    got = outcome.decoded.hashes()
    wrong = [key.removesuffix("_sha256") for key in got if got[key] != case[key]]
    if wrong:
        return dict(row, passed=False, detail=f"{', '.join(wrong)} differ")
    return dict(row, passed=True, detail="grid, positions and faces match")


def run(args: argparse.Namespace) -> int:
    """Run the cases chosen by ``args``; 0 if all pass, 1 if any fails.

    Raises ValueError for an unknown case name or a decoder command without {in}/{out}."""
    try:
        cases = load_cases(args.case)
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None
    if args.decoder:
        decode, label = decoders.external(args.decoder), args.decoder
    elif args.reference:
        decode, label = decoders.reference, "reference decoder"
    else:
        decode, label = decoders.builtin, "meshseq_format"
    rows = [check_case(case, decode, not args.ignore_kinds) for case in cases]
    failed = sum(not row["passed"] for row in rows)
    if args.json:
        print(json.dumps({"decoder": label, "cases": len(rows), "failed": failed, "results": rows}, indent=2))
    else:
        width = max(len(row["case"]) for row in rows) if rows else 4
        print(f"decoder: {label}")
        print(f"{'case':<{width}}  {'level':<9}  {'expect':<12}  result  {'seconds':>7}  detail")
        for row in rows:
            print(f"{row['case']:<{width}}  {row['level']:<9}  {row['expect']:<12}  "
                  f"{'pass' if row['passed'] else 'FAIL':<6}  {row['seconds']:>7.3f}  {row['detail'][:80]}")
        print(f"{len(rows) - failed} of {len(rows)} cases passed" + (f", {failed} FAILED" if failed else ""))
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m meshseq_conformance", description=__doc__.split("\n\n")[1])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except ValueError as exc:
        parser.error(str(exc))
