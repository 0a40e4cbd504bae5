"""Mutation fuzzing of the built-in decoder: ``python -m meshseq_conformance.fuzz --count 100000 --seed 1``.

Mutates the positive conformance streams (``conformance.mutate``: most mutations rebuild
the container with fresh CRCs, so they reach the chunk parsers and the range decoders)
and decodes each one: ``decode``, ``inspect``, and streaming from the last frame through
a file object.  Input ``i`` depends only on ``(seed, i)``, so any finding is reproduced
with ``--start i --count 1 --save DIR``.

The inputs run in a child process whose address space is capped (RLIMIT_AS: its size
after warming up plus ``--memory-mb``); the parent kills and restarts it when an input
takes longer than ``--hang-seconds``.  Reports the count of each outcome, the slowest
input, the largest per-input allocation (tracemalloc, numpy's buffers included; or with
``--alloc-rss`` the input's peak RSS growth, measured at almost no cost) and the child's
peak RSS.  Exit status 1 on any exception not derived from ``MeshseqError``, a
hang, a crash, an input over ``--time-limit`` seconds or over ``--alloc-mb``.  With
``--differential`` each input also goes through the reference decoder, and a stream that
one of them accepts and the other refuses (or decodes differently) is a finding too.
The library runs under ``Limits`` whose budget is half of ``--alloc-mb``, so an
allocation over the bound is a finding against its own memory accounting.

``--seed-file F`` (repeatable) adds seeds: ``.msq`` streams, and ``.msq.glb`` files whose
stream is mutated (or, for some inputs, their JSON and bytes as glTF).  ``--target
readers`` fuzzes the converters' readers instead (``conformance.fuzz_readers``: glTF
JSON and binary chunks, OBJ text, ``.npz`` headers, tar headers, PC2), seeded with
files made by code plus any ``--seed-file`` of those kinds.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import queue
import random
import subprocess
import sys
import threading
import time
import traceback
import tracemalloc
from collections import Counter
from pathlib import Path

import meshseq_converters
import meshseq_format as ms
from meshseq_converters import gltf_extension
from meshseq_converters.gltf import glb_bytes, parse_container
from meshseq_format.limits import Limits

from . import decoders, fuzz_readers
from .mutate import mutate

CASES = Path(__file__).resolve().parent / "cases"


#: Seeds with more faces are left out: every mutation of the face-limit case (282,624
#: degenerate faces) would take seconds, mostly in the reference decoder.
SEED_MAX_FACES = 65536


def seed_streams(spec_version: str | None = None, files: list[str] = ()) -> list[bytes]:
    """The positive conformance streams of at most ``SEED_MAX_FACES`` faces (only those of
    ``spec_version`` if given), in name order, then ``files`` (``.msq`` streams or
    ``.msq.glb`` files carrying one)."""
    streams = []
    for case_file in sorted(CASES.glob("*/case.json")):
        case = json.loads(case_file.read_text(encoding="utf-8"))
        if (case["expect"] == "decode" and case["elements"]["faces"] <= SEED_MAX_FACES
                and spec_version in (None, case["spec_version"])):
            streams.append((case_file.parent / case["stream"]).read_bytes())
    return streams + [Path(f).read_bytes() for f in files]


def mutated(seeds: list[bytes], seed: int, index: int) -> bytes:
    """Input ``index`` of the run with ``seed``: a mutated stream, or for a ``.msq.glb``
    seed that file with its stream mutated (or its JSON and bytes, as glTF)."""
    rng = random.Random(f"{seed}:{index}")
    data = rng.choice(seeds)
    streams = [s for s in seeds if s[:4] != _GLB_MAGIC]
    if data[:4] != _GLB_MAGIC:
        return mutate(data, rng, streams)
    if rng.random() < 0.3:
        return fuzz_readers.mutated_file([(".glb", data)], rng)[1]
    return _with_stream(data, mutate(gltf_extension.stream(data), rng, streams))


_GLB_MAGIC = b"glTF"


def _with_stream(glb: bytes, stream: bytes) -> bytes:
    """``glb`` with its extension's stream replaced by ``stream`` (appended to the binary
    chunk as a new bufferView)."""
    document, binary = parse_container(glb, "seed")
    offset = len(binary) + (-len(binary) % 4)
    binary = binary + bytes(offset - len(binary)) + stream
    document["bufferViews"].append({"buffer": 0, "byteOffset": offset, "byteLength": len(stream)})
    document["buffers"][0]["byteLength"] = len(binary)
    document["extensions"][gltf_extension.EXTENSION]["sequences"][0]["bufferView"] = len(document["bufferViews"]) - 1
    return glb_bytes(document, binary)


def decode_everything(data: bytes, limits: Limits | None = None) -> None:
    """What the fuzz target exercises: whole decode, inspect, and a streaming seek; for a
    ``.msq.glb``, its sequence and the plain glTF it restores."""
    if data[:4] == _GLB_MAGIC:
        gltf_extension.sequence(data, "input.msq.glb", limits)
        gltf_extension.decode(data, "input.msq.glb", limits)
        return
    ms.decode(data, limits)
    ms.inspect(data)
    decoder = ms.StreamDecoder(io.BytesIO(data), limits)
    for _ in decoder.iter_grid_frames(decoder.header.n_frames - 1):
        pass


def classify(data: bytes, limits: Limits | None = None, run=None) -> tuple[str, str]:
    """``(outcome, detail)``: "decoded", an error kind, or "foreign" with the traceback's
    end; ``run(data)`` (default ``decode_everything`` under ``limits``) is what runs."""
    try:
        if run is None:
            decode_everything(data, limits)
        else:
            run(data)
    except ms.MeshseqError as exc:
        return decoders.KINDS.get(type(exc), type(exc).__name__), ""
    except Exception as exc:  # noqa: BLE001 - a foreign exception is what the fuzzer looks for
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return "foreign", f"{type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"
    return "decoded", ""


def differ(data: bytes) -> tuple[str, str]:
    """How the reference decoder's result differs from the built-in one's, and the two
    results: "" (same hashes, or both refuse with the same kind), "kind" (both refuse,
    different kinds: informative, section 12) or "accept" (one decodes, the other
    refuses, or the hashes differ: a conformance bug in one of them)."""
    ours, theirs = decoders.builtin_bytes(data), decoders.reference_bytes(data)
    detail = (f"built-in: {ours.error_kind or 'decoded'} {ours.message}; "
              f"reference: {theirs.error_kind or 'decoded'} {theirs.message}")
    if ours.decoded is None and theirs.decoded is None:
        return ("" if ours.error_kind == theirs.error_kind else "kind"), detail
    if ours.decoded is None or theirs.decoded is None or ours.decoded.hashes() != theirs.decoded.hashes():
        return "accept", detail
    return "", detail


# ---------------------------------------------------------------- the child process

def _address_space() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * 4096


class _PeakRss:
    """An input's allocation as the growth of the process's peak RSS (Linux: VmHWM, reset
    through ``/proc/self/clear_refs``) over its RSS when the input starts: the memory it
    touched, page by page, without tracemalloc's cost on every Python object (six times
    slower on the glTF reader's parsing).  Memory merely reserved is not counted (the
    address-space cap bounds it); the worker runs with glibc's mmap threshold fixed
    (``MALLOC_MMAP_THRESHOLD_``), so that freed large blocks go back to the system and
    the next input's growth is measured from a true baseline."""

    def start(self) -> None:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        self.base_kb = self._status("VmRSS")

    def growth(self) -> int:
        return max(0, self._status("VmHWM") - self.base_kb) * 1024

    @staticmethod
    def _status(field: str) -> int:
        with open("/proc/self/status") as f:
            return int(next(line.split()[1] for line in f if line.startswith(field + ":")))


def worker(args: argparse.Namespace) -> None:
    """Decode inputs start..start+count-1, one JSON line each on stdout (allocation 0 for
    every input with ``--no-alloc-trace``; peak RSS growth with ``--alloc-rss``).  The
    library runs under ``Limits`` whose budget is half of ``--alloc-mb``, so an
    allocation past the bound is a finding against the library's own accounting."""
    trace_alloc = not args.no_alloc_trace and not args.alloc_rss
    peak_rss = _PeakRss() if args.alloc_rss else None
    import resource
    import tempfile

    limits = Limits(max_sequence_bytes=int(args.alloc_mb * (1 << 19)), decode_expansion=16,
                    max_input_bytes=int(args.alloc_mb * (1 << 19)))
    folder = tempfile.mkdtemp(prefix="meshseq-fuzz-")
    if args.target == "readers":
        seeds = fuzz_readers.seed_files(args.seeds)
        meshseq_converters.save(fuzz_readers.seed_sequence(), os.path.join(folder, "base") + os.sep)
        base = os.path.join(folder, "base", sorted(os.listdir(os.path.join(folder, "base")))[0])

        def make(index: int):
            return fuzz_readers.mutated_file(seeds, random.Random(f"{args.seed}:{index}"))

        def run(item) -> None:
            fuzz_readers.load_file(*item, folder, base, limits)
        warm = [make(i) for i in range(20)]
    else:
        seeds = seed_streams(args.spec_version, args.seeds)

        def make(index: int):
            return mutated(seeds, args.seed, index)

        def run(item) -> None:
            decode_everything(item, limits)
        warm = seeds
    for item in warm:          # compile / load the numba kernels before the limits apply
        classify(item, run=run)
    limit = _address_space() + args.memory_mb * (1 << 20)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    if trace_alloc:
        tracemalloc.start()
    for index in range(args.start, args.start + args.count):
        try:
            item = make(index)
        except Exception as exc:  # noqa: BLE001 - a bug of the harness, reported as such
            print(json.dumps([index, "harness-error", repr(exc), 0.0, 0, 0]), flush=True)
            continue
        data = item if isinstance(item, bytes) else item[1]
        tracemalloc.reset_peak()
        base_bytes = tracemalloc.get_traced_memory()[0]
        if peak_rss is not None:
            peak_rss.start()
        t0 = time.perf_counter()
        outcome, detail = classify(item, run=run)
        seconds = time.perf_counter() - t0
        alloc = (tracemalloc.get_traced_memory()[1] - base_bytes if trace_alloc
                 else peak_rss.growth() if peak_rss is not None else 0)
        if args.differential and outcome != "foreign":
            disagreement, both = differ(data)
            if disagreement:
                outcome, detail = f"differ-{disagreement}", both
        print(json.dumps([index, outcome, detail, round(seconds, 6), alloc, len(data)]), flush=True)
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps(["done", rss_kb]), flush=True)


# ---------------------------------------------------------------- the parent

def _spawn(args: argparse.Namespace, start: int, count: int) -> tuple[subprocess.Popen, queue.Queue]:
    cmd = [sys.executable, "-m", "meshseq_conformance.fuzz", "--worker", "--target", args.target,
           "--seed", str(args.seed), "--alloc-mb", str(args.alloc_mb),
           *(arg for f in args.seeds for arg in ("--seed-file", f)), "--start", str(start),
           "--count", str(count), "--memory-mb", str(args.memory_mb)]
    cmd += ["--differential"] if args.differential else []
    cmd += ["--spec-version", args.spec_version] if args.spec_version else []
    cmd += ["--no-alloc-trace"] if args.no_alloc_trace else []
    cmd += ["--alloc-rss"] if args.alloc_rss else []
    env = dict(os.environ, MALLOC_MMAP_THRESHOLD_=str(128 << 10)) if args.alloc_rss else None
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parent.parent,
                            env=env)
    lines: queue.Queue = queue.Queue()

    def pump() -> None:
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return proc, lines


def fuzz(args: argparse.Namespace) -> dict:
    """Run ``args.count`` inputs from ``args.start``; the summary."""
    counts: Counter = Counter()
    findings, notes = [], []
    slowest = (0.0, None, 0)
    largest = (0, None, 0)
    peak_rss_kb = 0
    next_index, stop = args.start, args.start + args.count
    started = time.perf_counter()
    warmup = 600.0  # the first input waits for the child's imports and warm-up
    while next_index < stop:
        proc, lines = _spawn(args, next_index, stop - next_index)
        timeout = warmup
        while True:
            try:
                line = lines.get(timeout=timeout)
            except queue.Empty:
                proc.kill()
                proc.wait()
                counts["hang"] += 1
                findings.append({"index": next_index, "outcome": "hang",
                                 "detail": f"no result within {timeout:.0f} s"})
                next_index += 1
                break
            if line is None:
                proc.wait()
                if next_index < stop:
                    counts["crash"] += 1
                    findings.append({"index": next_index, "outcome": "crash",
                                     "detail": f"worker exited with status {proc.returncode}"})
                    next_index += 1
                break
            record = json.loads(line)
            if record[0] == "done":
                peak_rss_kb = max(peak_rss_kb, record[1])
                continue
            index, outcome, detail, seconds, alloc, size = record
            timeout = args.hang_seconds
            next_index = index + 1
            counts[outcome] += 1
            if outcome == "differ-kind" and len(notes) < 100:
                notes.append({"index": index, "detail": detail})
            if seconds > slowest[0]:
                slowest = (seconds, index, size)
            if alloc > largest[0]:
                largest = (alloc, index, size)
            problem = (outcome in ("foreign", "harness-error", "differ-accept") or seconds > args.time_limit
                       or alloc > args.alloc_mb * (1 << 20))
            if problem:
                findings.append({"index": index, "outcome": outcome, "detail": detail, "seconds": seconds,
                                 "alloc_bytes": alloc})
                print(f"  finding #{index}: {outcome} {detail} {seconds:.3f} s {alloc} B", file=sys.stderr, flush=True)
            if args.progress and (index + 1 - args.start) % args.progress == 0:
                print(f"  {index + 1 - args.start} inputs, {dict(counts)}", file=sys.stderr, flush=True)
        warmup = 600.0
    elapsed = time.perf_counter() - started
    if args.save and findings:
        save = Path(args.save)
        save.mkdir(parents=True, exist_ok=True)
        if args.target == "readers":
            seeds = fuzz_readers.seed_files(args.seeds)
            for f in findings:
                suffix, data = fuzz_readers.mutated_file(seeds, random.Random(f"{args.seed}:{f['index']}"))
                (save / f"input-{args.seed}-{f['index']}{suffix}").write_bytes(data)
        else:
            seeds = seed_streams(args.spec_version, args.seeds)
            for f in findings:
                data = mutated(seeds, args.seed, f["index"])
                suffix = ".msq.glb" if data[:4] == _GLB_MAGIC else ".msq"
                (save / f"input-{args.seed}-{f['index']}{suffix}").write_bytes(data)
    return {"target": args.target, "seed": args.seed, "start": args.start, "inputs": args.count,
            "seconds": round(elapsed, 1),
            "outcomes": dict(sorted(counts.items())),
            "slowest": {"seconds": slowest[0], "index": slowest[1], "bytes": slowest[2]},
            "largest_allocation": {"bytes": largest[0], "index": largest[1], "input_bytes": largest[2],
                                   "measure": "none" if args.no_alloc_trace else
                                   "peak RSS growth" if args.alloc_rss else "tracemalloc"},
            "worker_peak_rss_mb": round(peak_rss_kb / 1024, 1),
            "limits": {"time_limit_s": args.time_limit, "alloc_mb": args.alloc_mb,
                       "address_space_mb_over_warm_worker": args.memory_mb, "hang_s": args.hang_seconds},
            "findings": findings, "kind_differences": notes}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m meshseq_conformance.fuzz", description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=10000, help="number of mutated inputs (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=1, help="run seed (default: %(default)s)")
    parser.add_argument("--start", type=int, default=0, help="index of the first input (default: 0)")
    parser.add_argument("--time-limit", type=float, default=1.0, metavar="S",
                        help="an input decoding longer than this is a finding (default: %(default)s)")
    parser.add_argument("--hang-seconds", type=float, default=30.0, metavar="S",
                        help="kill the worker when one input takes this long (default: %(default)s)")
    parser.add_argument("--alloc-mb", type=float, default=64.0, metavar="MB",
                        help="a per-input tracemalloc peak above this is a finding (default: %(default)s)")
    parser.add_argument("--no-alloc-trace", action="store_true",
                        help="do not measure per-input allocations (tracemalloc slows decoding about six times; "
                             "the address-space cap stays), e.g. for long differential runs")
    parser.add_argument("--alloc-rss", action="store_true",
                        help="measure each input's allocation as its peak RSS growth (Linux; memory touched, not "
                             "merely reserved) instead of with tracemalloc: about as fast as --no-alloc-trace")
    parser.add_argument("--memory-mb", type=int, default=1024, metavar="MB",
                        help="address space the worker may add after warming up (RLIMIT_AS; default: %(default)s)")
    parser.add_argument("--differential", action="store_true",
                        help="also decode each input with the reference decoder; a stream one accepts and the other "
                             "refuses, or different hashes, is a finding (different error kinds are counted only)")
    parser.add_argument("--target", choices=("streams", "readers"), default="streams",
                        help="streams: the .msq decoder (and .msq.glb seeds' extension); readers: the converters' "
                             "readers (default: %(default)s)")
    parser.add_argument("--seed-file", dest="seeds", action="append", default=[], metavar="F",
                        help="a further seed file (repeatable): .msq/.msq.glb for streams; .gltf/.glb/.obj/.npz/"
                             ".tar/.pc2 for readers")
    parser.add_argument("--spec-version", metavar="V",
                        help="mutate only the positive cases of this spec version (e.g. 1.1; default: all)")
    parser.add_argument("--save", metavar="DIR", help="write each finding's input to DIR")
    parser.add_argument("--progress", type=int, default=0, metavar="N", help="report on stderr every N inputs")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args)
        return 0
    summary = fuzz(args)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{summary['inputs']} inputs ({args.target}, seed {args.seed}) in {summary['seconds']} s")
        for outcome, n in summary["outcomes"].items():
            print(f"  {outcome:<13} {n}")
        s, a = summary["slowest"], summary["largest_allocation"]
        print(f"slowest input: {s['seconds'] * 1000:.1f} ms (#{s['index']}, {s['bytes']} bytes)")
        print(f"largest allocation ({a['measure']}): {a['bytes'] / (1 << 20):.2f} MiB (#{a['index']}, "
              f"{a['input_bytes']} bytes)")
        print(f"worker peak RSS: {summary['worker_peak_rss_mb']} MiB")
        for n in summary["kind_differences"]:
            print(f"refused with different kinds #{n['index']}: {n['detail']}")
        for f in summary["findings"]:
            print(f"FINDING #{f['index']}: {f['outcome']} {f.get('detail', '')} "
                  f"{f.get('seconds', '')} s {f.get('alloc_bytes', '')} B")
    return 1 if summary["findings"] else 0


if __name__ == "__main__":
    sys.exit(main())
