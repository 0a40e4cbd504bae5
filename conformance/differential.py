"""Differential fuzzing of an external decoder against the built-in one:
``python -m meshseq_conformance.differential --count 10000 --seed 1``.

Each input is a mutated positive conformance stream (``meshseq_conformance.fuzz.mutated``: input
``i`` depends only on ``(seed, i)``).  It is decoded by ``meshseq_format`` and by a batch
decoder, one long-running process (by default the JavaScript decoder,
``node js/packages/decoder/tools/decode-batch.mjs``) that reads each stream as a u32
little-endian length and its bytes on stdin and answers one JSON line:
``{"outcome": "decoded", "grid_sha256", "positions_sha256", "faces_sha256"}`` or
``{"outcome": KIND, "message"}``.  A finding is a stream that one decoder accepts and
the other refuses, a decoded stream whose hashes differ, an exception of neither
decoder's error hierarchy, or no answer within ``--hang-seconds``.  Refusals of
different kinds are only counted (the kind is informative, spec section 12).  Prints
the count of each outcome; exit status 1 on any finding.
"""

from __future__ import annotations

import argparse
import json
import queue
import shlex
import struct
import subprocess
import sys
import threading
from collections import Counter
from pathlib import Path

from . import decoders
from .fuzz import mutated, seed_streams

PROJECT_ROOT = Path(__file__).resolve().parent.parent
JS_BATCH = "node js/packages/decoder/tools/decode-batch.mjs"
FINDINGS = ("accept", "hash", "foreign", "hang")


class BatchDecoder:
    """The external batch decoder process, answering one stream at a time."""

    def __init__(self, command: str, hang_seconds: float):
        self.command, self.hang_seconds = command, hang_seconds
        self._start()

    def _start(self) -> None:
        self.proc = subprocess.Popen(shlex.split(self.command), cwd=PROJECT_ROOT, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        self.lines: queue.Queue = queue.Queue()
        stdout = self.proc.stdout
        threading.Thread(target=lambda: [self.lines.put(line) for line in stdout] + [self.lines.put(None)],
                         daemon=True).start()

    def decode(self, data: bytes) -> dict:
        try:
            self.proc.stdin.write(struct.pack("<I", len(data)) + data)
            self.proc.stdin.flush()
            line = self.lines.get(timeout=self.hang_seconds)
        except queue.Empty:
            line = "hang"
        except BrokenPipeError:
            line = None
        if line is None or line == "hang":
            self.close()
            self._start()
            return {"outcome": "hang" if line == "hang" else "foreign", "message": "no answer (process restarted)"}
        return json.loads(line)

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()


def builtin_outcome(data: bytes) -> dict:
    """The built-in decoder's result in the batch decoder's terms."""
    try:
        outcome = decoders.builtin_bytes(data)
    except Exception as exc:  # noqa: BLE001 - a foreign exception is a finding
        return {"outcome": "foreign", "message": f"{type(exc).__name__}: {exc}"}
    if outcome.decoded is None:
        return {"outcome": outcome.error_kind, "message": outcome.message}
    return {"outcome": "decoded", **outcome.decoded.hashes()}


def compare(ours: dict, theirs: dict) -> str:
    """"same", "kind" (both refused, different kinds), or a finding of ``FINDINGS``."""
    if "foreign" in (ours["outcome"], theirs["outcome"]) or theirs["outcome"] == "hang":
        return "hang" if theirs["outcome"] == "hang" else "foreign"
    if (ours["outcome"] == "decoded") != (theirs["outcome"] == "decoded"):
        return "accept"
    if ours["outcome"] == "decoded":
        keys = ("grid_sha256", "positions_sha256", "faces_sha256")
        return "same" if all(ours[k] == theirs[k] for k in keys) else "hash"
    return "same" if ours["outcome"] == theirs["outcome"] else "kind"


def run(count: int, seed: int = 1, start: int = 0, command: str = JS_BATCH, hang_seconds: float = 30.0,
        save: Path | None = None, progress=None) -> dict:
    """Decode inputs ``start .. start + count - 1`` with both decoders; returns the
    summary: ``outcomes`` (built-in outcome per input: decoded or the error kind),
    ``comparison`` (same / kind / findings) and ``findings`` (index, what, both results)."""
    seeds = seed_streams()
    batch = BatchDecoder(command, hang_seconds)
    outcomes, comparison, findings = Counter(), Counter(), []
    try:
        for index in range(start, start + count):
            data = mutated(seeds, seed, index)
            ours, theirs = builtin_outcome(data), batch.decode(data)
            verdict = compare(ours, theirs)
            outcomes[ours["outcome"]] += 1
            comparison[verdict] += 1
            if verdict in FINDINGS:
                findings.append({"index": index, "finding": verdict, "builtin": ours, "batch": theirs})
                if save is not None:
                    save.mkdir(parents=True, exist_ok=True)
                    (save / f"seed{seed}-{index}.msq").write_bytes(data)
            if progress and (index - start + 1) % 1000 == 0:
                progress(f"{index - start + 1} of {count}: {dict(comparison)}")
    finally:
        batch.close()
    return {"count": count, "seed": seed, "start": start, "outcomes": dict(outcomes),
            "comparison": dict(comparison), "findings": findings}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m meshseq_conformance.differential",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--start", type=int, default=0)
    parser.add_argument("--batch", default=JS_BATCH, help=f"batch decoder command (default: {JS_BATCH!r})")
    parser.add_argument("--hang-seconds", type=float, default=30.0)
    parser.add_argument("--save", type=Path, help="write each finding's stream into this folder")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = parser.parse_args(argv)
    summary = run(args.count, args.seed, args.start, args.batch, args.hang_seconds, args.save,
                  progress=lambda line: print(line, file=sys.stderr, flush=True))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{summary['count']} inputs (seed {summary['seed']}, from {summary['start']})")
        print("built-in decoder:", ", ".join(f"{k} {v}" for k, v in sorted(summary["outcomes"].items())))
        print("comparison:", ", ".join(f"{k} {v}" for k, v in sorted(summary["comparison"].items())))
        for f in summary["findings"][:20]:
            print(f"finding {f['finding']} at input {f['index']}: built-in {f['builtin']}; batch {f['batch']}")
    return 1 if summary["findings"] else 0


if __name__ == "__main__":
    sys.exit(main())
