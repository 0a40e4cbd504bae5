"""Benchmark meshseq against what users would pick instead.

Methods, each at every ``--bits`` N (see bench/README.md):

- ``meshseq``: default encoder options.
- ``meshseq no-EVP``: ``error_prediction="none"`` (first-stage prediction only), to show
  what the error-vector prediction gains.
- ``draco/frame``: ``DracoPy.encode`` of every frame on its own with
  ``quantization_bits=N`` (edgebreaker, ``--draco-level``); sizes summed.
- ``xz deltas``: frame 0 and then frame-to-frame deltas of the quantised positions on
  meshseq's grid (origin = frame-0 minimum, step = frame-0 largest extent / (2^N - 1)),
  int32, plus the faces, compressed with ``lzma`` preset 9.  ``zstd-19 deltas`` is the
  same payload through zstandard level 19, when installed.

Everything a decoder needs is counted in the sizes.  Throughput is vertex-frames per
second of wall time (best of ``--repeat`` runs) with numba kernels warmed up first.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import lzma
import os
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import converters
import meshseq_format as msq
from meshseq_format.metrics import bpvf, kg_error, max_error, rms_error, snr_db
from meshseq_format.model import MeshSequence
from meshseq_format.options import EncodeOptions

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SEQUENCE = Path("..") / "shared" / "data" / "seq" / "samba" / "samba.obj.tar.xz"
DRACO_ID_ATTRIBUTE = 7


# ---------------------------------------------------------------- helpers

def _timed(fn: Callable[[], object], repeat: int) -> tuple[object, float]:
    """``fn()``'s result and its best wall time over ``repeat`` runs."""
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return result, best


def _row(method: str, bits: int, seq: MeshSequence, n_bytes: int, decoded: np.ndarray,
         encode_s: float, decode_s: float) -> dict:
    vf = seq.n_vertices * seq.n_frames
    return {
        "method": method, "bits": bits, "bytes": n_bytes,
        "bpvf": bpvf(n_bytes, seq.n_vertices, seq.n_frames),
        "snr_db": snr_db(seq.positions, decoded),
        "kg_error": kg_error(seq.positions, decoded),
        "max_error": max_error(seq.positions, decoded),
        "rms_error": rms_error(seq.positions, decoded),
        "encode_s": encode_s, "decode_s": decode_s,
        "encode_vfps": vf / encode_s, "decode_vfps": vf / decode_s,
    }


# ---------------------------------------------------------------- methods

def bench_meshseq(seq: MeshSequence, bits: int, repeat: int, **options) -> dict:
    opts = EncodeOptions(bits=bits, **options)
    data, encode_s = _timed(lambda: msq.encode(seq, opts), repeat)
    decoded, decode_s = _timed(lambda: msq.decode(data), repeat)
    method = "meshseq" if not options else "meshseq no-EVP"
    return _row(method, bits, seq, len(data), decoded.positions, encode_s, decode_s)


def bench_draco(seq: MeshSequence, bits: int, repeat: int, level: int) -> dict:
    """Draco on every frame.  Draco reorders vertices; the reconstruction is measured
    through a second, untimed encoding that carries each vertex's index as an
    attribute, after checking that it decodes to the same positions."""
    import DracoPy

    faces = seq.faces.astype(np.uint32)
    frames = seq.positions

    def encode() -> list[bytes]:
        return [DracoPy.encode(p, faces, quantization_bits=bits, compression_level=level) for p in frames]

    def decode(buffers: list[bytes]) -> list[np.ndarray]:
        return [np.asarray(DracoPy.decode(b).points) for b in buffers]

    buffers, encode_s = _timed(encode, repeat)
    points, decode_s = _timed(lambda: decode(buffers), repeat)

    ids = np.arange(seq.n_vertices, dtype=np.uint32)[:, None]
    decoded = np.empty_like(frames)
    for t, p in enumerate(frames):
        mesh = DracoPy.decode(DracoPy.encode(p, faces, quantization_bits=bits, compression_level=level,
                                             generic_attributes={DRACO_ID_ATTRIBUTE: ids}))
        order = np.asarray(mesh.get_attribute_by_unique_id(DRACO_ID_ATTRIBUTE)["data"]).ravel().astype(np.int64)
        tagged = np.asarray(mesh.points)
        if len(order) != seq.n_vertices or not np.array_equal(np.unique(tagged, axis=0),
                                                              np.unique(points[t], axis=0)):
            raise RuntimeError(f"Draco frame {t}: cannot match decoded vertices to the input")
        decoded[t, order] = tagged
    return _row("draco/frame", bits, seq, sum(len(b) for b in buffers), decoded, encode_s, decode_s)


def _grid(frame0: np.ndarray, bits: int) -> tuple[np.ndarray, float]:
    lo = frame0.astype(np.float64).min(axis=0)
    extent = float((frame0.astype(np.float64).max(axis=0) - lo).max())
    return lo, (extent / ((1 << bits) - 1) if extent > 0 else 1.0)


HEADER = struct.Struct("<4d3I")


def delta_payload(seq: MeshSequence, bits: int) -> bytes:
    """Header (origin, step, T, V, F), int32 faces, frame 0 and then frame-to-frame
    deltas of the int32 grid coordinates."""
    origin, step = _grid(seq.positions[0], bits)
    q = np.floor((seq.positions.astype(np.float64) - origin) / step + 0.5).astype(np.int32)
    deltas = np.concatenate([q[:1], np.diff(q, axis=0)])
    header = HEADER.pack(*origin, step, seq.n_frames, seq.n_vertices, seq.n_faces)
    return header + seq.faces.astype(np.int32).tobytes() + deltas.tobytes()


def undelta_payload(payload: bytes) -> tuple[np.ndarray, np.ndarray]:
    *origin, step, n_frames, n_vertices, n_faces = HEADER.unpack_from(payload)
    offset = HEADER.size
    faces = np.frombuffer(payload, np.int32, 3 * n_faces, offset).reshape(-1, 3)
    offset += 12 * n_faces
    deltas = np.frombuffer(payload, np.int32, 3 * n_vertices * n_frames, offset).reshape(n_frames, n_vertices, 3)
    q = np.cumsum(deltas, axis=0, dtype=np.int64)
    return (np.asarray(origin) + q * step).astype(np.float32), faces


def bench_deltas(seq: MeshSequence, bits: int, repeat: int, name: str,
                 compress: Callable[[bytes], bytes], decompress: Callable[[bytes], bytes]) -> dict:
    data, encode_s = _timed(lambda: compress(delta_payload(seq, bits)), repeat)
    (positions, _), decode_s = _timed(lambda: undelta_payload(decompress(data)), repeat)
    return _row(name, bits, seq, len(data), positions, encode_s, decode_s)


def delta_codecs() -> list[tuple[str, Callable[[bytes], bytes], Callable[[bytes], bytes]]]:
    codecs = [("xz deltas", lambda b: lzma.compress(b, preset=9), lzma.decompress)]
    try:
        import zstandard
    except ImportError:
        print("note: zstandard not installed; zstd row skipped (pip install zstandard)", file=sys.stderr)
        return codecs
    codecs.append(("zstd-19 deltas", zstandard.ZstdCompressor(level=19).compress,
                   zstandard.ZstdDecompressor().decompress))
    return codecs


# ---------------------------------------------------------------- report

def ratios(rows: list[dict], bits: int) -> dict:
    """meshseq against Draco and xz at one bit depth; > 1 means meshseq is better."""
    by = {r["method"]: r for r in rows if r["bits"] == bits}
    ours, out = by["meshseq"], {}
    if "draco/frame" in by:
        draco = by["draco/frame"]
        out["bpvf_draco_over_meshseq"] = draco["bpvf"] / ours["bpvf"]
        out["decode_throughput_meshseq_over_draco"] = ours["decode_vfps"] / draco["decode_vfps"]
        out["encode_throughput_meshseq_over_draco"] = ours["encode_vfps"] / draco["encode_vfps"]
    if "xz deltas" in by:
        out["bpvf_xz_over_meshseq"] = by["xz deltas"]["bpvf"] / ours["bpvf"]
    if "meshseq no-EVP" in by:
        out["evp_saving_percent"] = 100 * (1 - ours["bpvf"] / by["meshseq no-EVP"]["bpvf"])
    return out


def print_report(seq: MeshSequence, rows: list[dict], all_ratios: dict) -> None:
    vf = seq.n_vertices * seq.n_frames
    print(f"\n{seq.name or 'sequence'}: {seq.n_frames} frames x {seq.n_vertices:,} vertices, "
          f"{seq.n_faces:,} faces ({vf:,} vertex-frames; raw float32 {12 * vf / 1e6:.1f} MB)\n")
    print(f"{'method':<16} {'bits':>4} {'bytes':>11} {'bpvf':>8} {'snr_db':>7} {'KG %':>8} "
          f"{'enc Mvf/s':>10} {'dec Mvf/s':>10}")
    for r in rows:
        print(f"{r['method']:<16} {r['bits']:>4} {r['bytes']:>11,} {r['bpvf']:>8.3f} {r['snr_db']:>7.2f} "
              f"{r['kg_error']:>8.4f} {r['encode_vfps'] / 1e6:>10.3f} {r['decode_vfps'] / 1e6:>10.3f}")
    print()
    print("ratios (> 1: meshseq better): bpvf of the other method / meshseq's; "
          "throughput of meshseq / Draco's")
    for bits, rat in all_ratios.items():
        parts = []
        if "bpvf_draco_over_meshseq" in rat:
            parts.append(f"bpvf vs Draco {rat['bpvf_draco_over_meshseq']:.2f}x")
        if "bpvf_xz_over_meshseq" in rat:
            parts.append(f"bpvf vs xz {rat['bpvf_xz_over_meshseq']:.2f}x")
        if "decode_throughput_meshseq_over_draco" in rat:
            parts.append(f"decode speed vs Draco {rat['decode_throughput_meshseq_over_draco']:.2f}x")
            parts.append(f"encode speed vs Draco {rat['encode_throughput_meshseq_over_draco']:.2f}x")
        if "evp_saving_percent" in rat:
            parts.append(f"error-vector prediction saves {rat['evp_saving_percent']:.1f}%")
        print(f"  {bits:>2} bits: " + ", ".join(parts))


# ---------------------------------------------------------------- entry point

def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bits", type=int, nargs="+", default=[8, 10, 12], metavar="N",
                        help="quantisation bits to run (default: 8 10 12)")
    parser.add_argument("--sequence", default=str(DEFAULT_SEQUENCE),
                        help="input sequence, relative to the project root or absolute "
                             "(default: %(default)s)")
    parser.add_argument("--frames", type=int, metavar="T", help="use only the first T frames")
    parser.add_argument("--repeat", type=int, default=1, metavar="R",
                        help="time each run R times and keep the best (default: %(default)s)")
    parser.add_argument("--draco-level", type=int, default=7, metavar="L",
                        help="Draco compression level 0..10 (default: %(default)s, draco_encoder's default)")
    parser.add_argument("--json", metavar="OUT", help="also write the results as JSON to OUT")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    path = Path(args.sequence)
    if not path.is_absolute():
        path = PROJECT_ROOT / path
    if not path.exists():
        message = f"sequence not found: {args.sequence} (pass --sequence)"
        if os.environ.get("CI", "").lower() == "true":
            print(f"bench_codec: error: {message}; CI=true: missing data is an error", file=sys.stderr)
            return 1
        print(f"bench_codec: skipped: {message}", file=sys.stderr)
        return 0
    have_draco = importlib.util.find_spec("DracoPy") is not None
    if not have_draco:
        print("bench_codec: Draco rows skipped: DracoPy is not installed (pip install DracoPy)", file=sys.stderr)

    print(f"loading {args.sequence} ...", file=sys.stderr)
    seq = converters.load(str(path))
    if args.frames:
        seq = MeshSequence(seq.positions[:args.frames], seq.faces, fps=seq.fps, name=seq.name)
    if not seq.name:
        seq = MeshSequence(seq.positions, seq.faces, fps=seq.fps, name=path.name.split(".")[0])

    print("warming up the codec kernels ...", file=sys.stderr)
    warm = MeshSequence(seq.positions[:3], seq.faces, fps=seq.fps)
    for options in ({}, {"error_prediction": "none"}):
        msq.decode(msq.encode(warm, EncodeOptions(bits=args.bits[0], **options)))

    rows: list[dict] = []
    codecs = delta_codecs()
    for bits in args.bits:
        print(f"{bits} bits ...", file=sys.stderr)
        rows.append(bench_meshseq(seq, bits, args.repeat))
        rows.append(bench_meshseq(seq, bits, args.repeat, error_prediction="none"))
        if have_draco:
            rows.append(bench_draco(seq, bits, args.repeat, args.draco_level))
        for name, compress, decompress in codecs:
            rows.append(bench_deltas(seq, bits, args.repeat, name, compress, decompress))
    all_ratios = {bits: ratios(rows, bits) for bits in args.bits}
    print_report(seq, rows, all_ratios)
    if args.json:
        report = {"sequence": args.sequence, "frames": seq.n_frames, "vertices": seq.n_vertices,
                  "faces": seq.n_faces, "draco_level": args.draco_level, "repeat": args.repeat,
                  "rows": rows, "ratios": {str(b): r for b, r in all_ratios.items()}}
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
