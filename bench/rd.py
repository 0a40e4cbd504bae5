"""Rate-distortion study: meshseq, its ablations and the baselines on the same grid.

For every sequence and every method, at every ``--bits`` N (and, for PCA, every basis
size k), one row: size, bpvf with and without frame 0, the paper's SNR, the
Karni-Gotsman error, max and RMS error relative to the bounding-box diagonal, encode
and decode throughput and peak memory.  Rows go to ``OUT/rd-<sequence>.json`` and
``.csv``, rewritten after every row.  Methods and columns: bench/README.md.

    python3 -m bench.rd                                  # samba and the moving glTF samples
    python3 -m bench.rd --sequence x.npz --bits 8 12 --methods meshseq* draco
"""

from __future__ import annotations

import argparse
import csv
import fnmatch
import io
import json
import math
import os
import sys
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

import meshseq_converters
import meshseq_format as msq
from meshseq_format.bytesio import write_atomically
from meshseq_format.errors import MeshseqError
from meshseq_format.metrics import bpvf, kg_error, max_error, rms_error, snr_db
from meshseq_format.model import MeshSequence
from meshseq_format.quantize import Grid

from .baselines import deltas, draco, elp, gltfpack, meshopt, pca

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DATA = Path("..") / "shared" / "data"
SAMBA = DATA / "seq" / "samba" / "samba.obj.tar.xz"
GLTF = DATA / "gltf"

#: meshseq ablations: name -> EncodeOptions fields on top of the defaults.
MESHSEQ_VARIANTS = {
    "meshseq": {},
    "meshseq-no-evp": {"error_prediction": "none"},
    "meshseq-thresholds": {"error_prediction": "thresholds"},
    "meshseq-lagrange": {"weights": "lagrange"},
    "meshseq-uniform": {"weights": "uniform"},
    "meshseq-key30": {"keyframe_interval": 30},
    "meshseq-1.0": {"references": 1, "extrapolation": False, "low_rank": False, "residual_coding": "plain",
                    "rotation": False},
    "meshseq-1.1": {"low_rank": False, "residual_coding": "plain", "rotation": False},
    "meshseq-no-ref": {"references": 1},
    "meshseq-no-extrap": {"extrapolation": False},
    "meshseq-no-low-rank": {"low_rank": False},
    "meshseq-no-rotation": {"rotation": False},
    "meshseq-plain-residuals": {"residual_coding": "plain"},
}


@dataclass(frozen=True)
class Method:
    """encode(seq, bits) -> bytes and decode(bytes) -> output are timed; positions(seq,
    bits, output) -> (T, V, 3) in the input's vertex order is not (Draco's vertex
    matching).  ``knob`` is a method's own rate setting besides bits (PCA's k)."""

    name: str
    encode: Callable[[MeshSequence, int], bytes]
    decode: Callable[[bytes], object]
    positions: Callable[[MeshSequence, int, object], np.ndarray] = lambda seq, bits, out: out.positions
    knob: dict = field(default_factory=dict)
    child_process: bool = False


def _meshseq(options: dict) -> tuple[Callable, Callable]:
    return (lambda seq, bits: msq.encode(seq, msq.EncodeOptions(bits=bits, **options)), msq.decode)


def methods(draco_level: int, pca_k: list[int], fps: float) -> list[Method]:
    """Every method of the study, PCA once per basis size; ``fps``: the sequence's frame
    rate, at which gltfpack's output is sampled back."""
    out = [Method(name, *_meshseq(options)) for name, options in MESHSEQ_VARIANTS.items()]
    out.append(Method("elp", elp.encode, elp.decode))
    out += [Method(f"pca-k{k}", lambda seq, bits, k=k: pca.encode(seq, pca.PcaOptions(bits, k)), pca.decode,
                   knob={"k": k}) for k in pca_k]
    out.append(Method("draco", partial(_draco_encode, level=draco_level), draco.decode,
                      partial(_draco_positions, level=draco_level)))
    for name in deltas.compressors():
        out.append(Method(f"{name}-deltas", partial(deltas.encode, compressor=name),
                          partial(deltas.decode, compressor=name)))
    for mode, zstd in (("positions", False), ("deltas", False), ("deltas", True)):
        out.append(Method(f"meshopt-{mode}" + ("-zstd" if zstd else ""),
                          partial(meshopt.encode, mode=mode, zstd=zstd), partial(meshopt.decode, zstd=zstd),
                          child_process=True))
    for mode in gltfpack.MODES:
        out.append(Method(f"gltfpack{mode}", partial(gltfpack.encode, mode=mode),
                          partial(gltfpack.decode, fps=fps), gltfpack.positions, child_process=True))
    return out


def _draco_encode(seq: MeshSequence, bits: int, level: int) -> bytes:
    return draco.encode(seq, bits, level)


def _draco_positions(seq: MeshSequence, bits: int, frames: list[np.ndarray], level: int) -> np.ndarray:
    return draco.input_order(seq, frames, bits, level)


def unavailable(name: str) -> str | None:
    """Why a method cannot run here, or None."""
    import importlib.util

    if name == "draco" and importlib.util.find_spec("DracoPy") is None:
        return "DracoPy is not installed"
    if name.startswith("pca") and importlib.util.find_spec("zstandard") is None:
        return "zstandard is not installed"
    if name.startswith("meshopt"):
        return meshopt.available()
    if name.startswith("gltfpack"):
        return gltfpack.available()
    return None


# ---------------------------------------------------------------- measuring


def _timed(fn: Callable[[], object], repeat: int) -> tuple[object, float]:
    best, result = math.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return result, best


def _peak_mib(fn: Callable[[], object]) -> float:
    """Peak of Python-tracked allocations (numpy arrays included) while ``fn`` runs."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def _first_frames(seq: MeshSequence, n: int) -> MeshSequence:
    return MeshSequence(seq.positions[:n], seq.faces, fps=seq.fps, name=seq.name, submeshes=seq.submeshes)


def measure(method: Method, seq: MeshSequence, bits: int, repeat: int, memory: bool) -> dict:
    """One row: ``method`` on ``seq`` at ``bits``, errors on its actual decoded output."""
    data, encode_s = _timed(lambda: method.encode(seq, bits), repeat)
    output, decode_s = _timed(lambda: method.decode(data), repeat)
    decoded = method.positions(seq, bits, output)
    frame0 = len(method.encode(_first_frames(seq, 1), bits))
    grid = Grid.for_frame(seq.positions[0], bits)
    on_grid = grid.dequantize(grid.quantize(seq.positions))
    lo, hi = seq.positions.min(axis=(0, 1)), seq.positions.max(axis=(0, 1))
    diagonal = float(np.linalg.norm(hi.astype(np.float64) - lo))
    vf, n = seq.n_vertices * seq.n_frames, len(data)
    row = {
        "sequence": seq.name, "method": method.name, "bits": bits, **method.knob,
        "bytes": n, "bytes_frame0": frame0,
        "bpvf": bpvf(n, seq.n_vertices, seq.n_frames),
        "bpvf_without_frame0": (8.0 * (n - frame0) / (seq.n_vertices * (seq.n_frames - 1))
                                if seq.n_frames > 1 else None),
        "snr_db": snr_db(seq.positions, decoded), "kg_error": kg_error(seq.positions, decoded),
        "max_error_rel": max_error(seq.positions, decoded) / diagonal,
        "rms_error_rel": rms_error(seq.positions, decoded) / diagonal,
        "lossless_on_grid": bool(np.array_equal(decoded, on_grid)),
        "encode_s": encode_s, "decode_s": decode_s,
        "encode_vfps": vf / encode_s, "decode_vfps": vf / decode_s,
        "encode_peak_mib": None, "decode_peak_mib": None,
        "child_process": method.child_process,
    }
    if memory:
        row["encode_peak_mib"] = _peak_mib(lambda: method.encode(seq, bits))
        row["decode_peak_mib"] = _peak_mib(lambda: method.decode(data))
    return row


# ---------------------------------------------------------------- inputs and outputs


def default_sequences() -> list[Path]:
    """samba and every glTF sample of ../shared/data/gltf (only moving ones are kept)."""
    gltf_files = sorted(p for p in (PROJECT_ROOT / GLTF).glob("*/*") if p.suffix in (".glb", ".gltf"))
    return [SAMBA, *(p.relative_to(PROJECT_ROOT) for p in gltf_files)]


def load(path: Path, fps: float, frames: int | None) -> MeshSequence | None:
    """The sequence at ``path`` (first ``frames`` frames), or None if it does not move.
    Explicit frame times are dropped: no baseline stores them."""
    seq = meshseq_converters.load(str(path), fps=fps if path.suffix in (".glb", ".gltf") else None)
    name = seq.name or path.name.split(".")[0]
    seq = MeshSequence(seq.positions[:frames] if frames else seq.positions, seq.faces, fps=seq.fps,
                       name=name, submeshes=seq.submeshes)
    if seq.n_frames < 2 or np.all(seq.positions == seq.positions[:1]):
        return None
    return seq


COLUMNS = ["sequence", "method", "bits", "k", "bytes", "bytes_frame0", "bpvf", "bpvf_without_frame0", "snr_db",
           "kg_error", "max_error_rel", "rms_error_rel", "lossless_on_grid", "encode_s", "decode_s",
           "encode_vfps", "decode_vfps", "encode_peak_mib", "decode_peak_mib", "child_process"]


def _json_safe(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


def dump_json(report: dict) -> str:
    """The result as JSON with one line per row (small files, readable diffs)."""
    head = json.dumps({k: v for k, v in report.items() if k != "rows"})[:-1]
    rows = ",\n".join(json.dumps(r) for r in report["rows"])
    return f"{head}, \"rows\": [\n{rows}\n]}}\n"


def write_results(out_dir: Path, seq: MeshSequence, source: str, rows: list[dict], notes: list[str]) -> None:
    """``rd-<name>.json`` (sequence facts, notes, rows) and ``rd-<name>.csv``, atomically."""
    report = {"sequence": seq.name, "source": source, "frames": seq.n_frames, "vertices": seq.n_vertices,
              "faces": seq.n_faces, "fps": seq.fps, "notes": notes,
              "rows": [{k: _json_safe(v) for k, v in r.items()} for r in rows]}
    write_atomically(str(out_dir / f"rd-{seq.name}.json"), dump_json(report).encode())
    text = io.StringIO()
    writer = csv.DictWriter(text, COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_atomically(str(out_dir / f"rd-{seq.name}.csv"), text.getvalue().encode())


def _pca_runs(seq: MeshSequence, bits: int, k: int, ks: list[int], ranks: dict) -> bool:
    """A PCA basis size is run up to the trajectory matrix's rank r, and the smallest
    k >= r once (full rank, lossless on the grid); larger k give the same stream."""
    if bits not in ranks:
        ranks[bits] = pca.rank(seq, bits)
    r = ranks[bits]
    return k <= r or k == min(m for m in ks if m >= r)


def run_sequence(seq: MeshSequence, source: str, chosen: list[Method], args: argparse.Namespace,
                 out_dir: Path) -> list[dict]:
    rows: list[dict] = []
    notes: list[str] = []
    previous = out_dir / f"rd-{seq.name}.json"
    if args.update and previous.exists():
        names = {m.name for m in chosen}
        old = json.loads(previous.read_text())
        rows = [r for r in old["rows"] if r["method"] not in names]
        notes = [n for n in old["notes"] if n.split(":")[0].split(" at ")[0] not in names]
    ranks: dict[int, int] = {}
    print(f"{seq.name}: {seq.n_frames} frames x {seq.n_vertices:,} vertices, {seq.n_faces:,} faces",
          file=sys.stderr)
    for method in chosen:
        reason = unavailable(method.name)
        if reason:
            notes.append(f"{method.name}: skipped: {reason}")
            print(f"  {notes[-1]}", file=sys.stderr)
            continue
        method.decode(method.encode(_first_frames(seq, 2), args.bits[0]))   # warm up (numba, caches)
        for bits in args.bits:
            if "k" in method.knob and (bits not in args.pca_bits
                                       or not _pca_runs(seq, bits, method.knob["k"], args.pca_k, ranks)):
                continue
            try:
                row = measure(method, seq, bits, args.repeat, bits in args.memory_bits)
            except (MeshseqError, RuntimeError) as err:
                notes.append(f"{method.name} at {bits} bits: failed: {err}")
                print(f"  {notes[-1]}", file=sys.stderr)
                continue
            if "k" in method.knob:
                row["k"] = min(method.knob["k"], ranks[bits])   # the basis size actually stored
            rows.append(row)
            print(f"  {method.name:<20} {bits:>2} bits  {row['bpvf']:8.3f} bpvf  {row['snr_db']:7.2f} dB  "
                  f"KG {row['kg_error']:8.4f} %  enc {row['encode_vfps'] / 1e6:6.2f}  "
                  f"dec {row['decode_vfps'] / 1e6:6.2f} Mvf/s", file=sys.stderr)
            write_results(out_dir, seq, source, rows, notes)
    write_results(out_dir, seq, source, rows, notes)
    return rows


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", nargs="+", metavar="PATH",
                        help="inputs meshseq_converters.load reads, relative to the project root or absolute "
                             "(default: samba and the moving glTF samples of ../shared/data/gltf)")
    parser.add_argument("--bits", type=int, nargs="+", default=list(range(6, 15)), metavar="N",
                        help="quantisation bits (default: 6 to 14)")
    parser.add_argument("--methods", nargs="+", default=["*"], metavar="PATTERN",
                        help="method names or shell patterns (default: all; see bench/README.md)")
    parser.add_argument("--pca-k", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64], metavar="K",
                        help="PCA basis sizes (default: %(default)s)")
    parser.add_argument("--pca-bits", type=int, nargs="+", default=[8, 10, 12, 14], metavar="N",
                        help="bit depths at which PCA runs, if also in --bits (default: %(default)s)")
    parser.add_argument("--fps", type=float, default=30.0, help="sampling rate of glTF inputs (default: 30)")
    parser.add_argument("--frames", type=int, metavar="T", help="use only the first T frames")
    parser.add_argument("--repeat", type=int, default=1, metavar="R",
                        help="time each run R times and keep the best (default: 1)")
    parser.add_argument("--draco-level", type=int, default=7, metavar="L",
                        help="Draco compression level 0..10 (default: 7, draco_encoder's)")
    parser.add_argument("--memory-bits", type=int, nargs="*", default=[12], metavar="N",
                        help="bit depths at which to measure peak memory, in extra untimed runs "
                             "(default: 12; none: give the option without a value)")
    parser.add_argument("--update", action="store_true",
                        help="keep the other methods' rows (and notes) of an existing OUT/rd-<sequence>.json")
    parser.add_argument("--out", default="bench/results", metavar="DIR",
                        help="output folder, relative to the project root (default: %(default)s)")
    return parser.parse_args(argv)


def sequence_paths(given: list[str] | None, default: list[Path]) -> list[Path]:
    """The inputs a bench script was given (else ``default``), relative ones under the project root."""
    paths = [Path(p) for p in given] if given else default
    return [p if p.is_absolute() else PROJECT_ROOT / p for p in paths]


def missing_data(paths: list[Path], tool: str) -> int | None:
    """None when every input exists; else report the first missing one and return the exit
    status: 1 under CI=true (missing data is an error there), 0 (a skip) elsewhere."""
    missing = [p for p in paths if not p.exists()]
    if not missing and paths:
        return None
    message = f"sequence not found: {missing[0] if missing else PROJECT_ROOT / GLTF}"
    if os.environ.get("CI", "").lower() == "true":
        print(f"{tool}: error: {message}; CI=true: missing data is an error", file=sys.stderr)
        return 1
    print(f"{tool}: skipped: {message} (pass --sequence)", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    paths = sequence_paths(args.sequence, default_sequences())
    absent = missing_data(paths, "rd")
    if absent is not None:
        return absent
    names = [m.name for m in methods(args.draco_level, args.pca_k, 30.0)]
    chosen = [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in args.methods)]
    if not chosen:
        print(f"rd: error: no method matches {' '.join(args.methods)} (known: {', '.join(names)})",
              file=sys.stderr)
        return 1
    out_dir = Path(args.out) if Path(args.out).is_absolute() else PROJECT_ROOT / args.out
    out_dir.mkdir(parents=True, exist_ok=True)
    for path in paths:
        try:
            seq = load(path, args.fps, args.frames)
        except MeshseqError as err:
            print(f"rd: error: {err}", file=sys.stderr)
            return 1
        if seq is None:
            print(f"{path.name}: not animated (one frame, or no vertex moves); skipped", file=sys.stderr)
            continue
        every = methods(args.draco_level, sorted(set(args.pca_k)), seq.fps)
        run_sequence(seq, os.path.relpath(path, PROJECT_ROOT), [m for m in every if m.name in chosen], args,
                     out_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
