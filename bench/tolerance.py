"""Rate-distortion of ``--max-error`` (a tolerance) against the lossless grid (``--bits``).

Per sequence, two curves: the lossless grid at ``--bits`` N, and the tolerance at
E = extent * 2^-k (extent: frame 0's largest side), each point with its bpvf, its
Karni-Gotsman error and its worst per-coordinate error.  Then the two comparisons the
issue asks for, per N:

- at equal worst error: the tolerance E = half the N-bit step (the grid's own worst
  error), coded directly;
- at equal KG error: the tolerance curve's bpvf at the N-bit grid's KG error,
  interpolated linearly in (log KG, bpvf) between the two tolerance points around it.

Every tolerance point is checked: no decoded coordinate farther than E from the input.
Rows go to ``OUT/tolerance.json``; the table is printed.

    python3 -m bench.tolerance                              # samba and CesiumMan
    python3 -m bench.tolerance --sequence x.glb --bits 10 12
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import meshseq_format as msq
from meshseq_format.bytesio import write_atomically
from meshseq_format.metrics import bpvf, kg_error
from meshseq_format.model import MeshSequence

from .rd import GLTF, PROJECT_ROOT, SAMBA, load

DEFAULT_SEQUENCES = [SAMBA, GLTF / "CesiumMan" / "CesiumMan.glb"]


def _worst(seq: MeshSequence, decoded: MeshSequence) -> float:
    return float(np.abs(decoded.positions.astype(np.float64) - seq.positions.astype(np.float64)).max())


def point(seq: MeshSequence, options: msq.EncodeOptions) -> dict:
    """bpvf, KG error and worst coordinate error of one coding; for a tolerance, also its
    step ratio (2 E / step: the encoder's choice) and the check that it holds."""
    data = msq.encode(seq, options)
    decoded = msq.decode(data)
    step = msq.inspect(data)["step"]
    row = {"bits": options.bits, "max_error": options.max_error, "bpvf": bpvf(len(data), seq.n_vertices, seq.n_frames),
           "kg_error": kg_error(seq, decoded), "worst": _worst(seq, decoded), "step": step}
    if options.max_error is not None:
        if row["worst"] > options.max_error:
            raise AssertionError(f"{seq.name}: a coordinate decodes {row['worst']} from the input, beyond "
                                 f"E = {options.max_error}")
        row["ratio"] = 2 * options.max_error / step
    return row


def at_kg(curve: list[dict], kg: float) -> float | None:
    """The curve's bpvf at KG error ``kg``: log-linear between two neighbouring points
    (in the curve's order, E) whose KG errors enclose it; the lowest such bpvf if the
    curve crosses ``kg`` more than once (a tiny sequence's KG error need not fall with E)."""
    found = []
    for r0, r1 in zip(curve, curve[1:], strict=False):
        (k0, b0), (k1, b1) = sorted([(r0["kg_error"], r0["bpvf"]), (r1["kg_error"], r1["bpvf"])])
        if k0 <= kg <= k1 and k0 > 0:
            f = 0.0 if k1 == k0 else (math.log(kg) - math.log(k0)) / (math.log(k1) - math.log(k0))
            found.append(b0 + f * (b1 - b0))
    return min(found, default=None)


def study(seq: MeshSequence, bits: list[int], exponents: list[float]) -> dict:
    extent = float(np.ptp(seq.positions[0].astype(np.float64), axis=0).max())
    lossless = [point(seq, msq.EncodeOptions(bits=n)) for n in bits]
    tolerance = [dict(point(seq, msq.EncodeOptions(max_error=extent * 2.0 ** -k)), k=k) for k in exponents]
    comparisons = []
    for row in lossless:
        same_worst = point(seq, msq.EncodeOptions(max_error=row["step"] / 2))
        comparisons.append({"bits": row["bits"], "bpvf": row["bpvf"], "kg_error": row["kg_error"],
                            "tolerance_at_same_worst": same_worst,
                            "tolerance_bpvf_at_same_kg": at_kg(tolerance, row["kg_error"])})
    return {"sequence": seq.name, "vertices": seq.n_vertices, "frames": seq.n_frames, "extent": extent,
            "lossless": lossless, "tolerance": tolerance, "comparisons": comparisons}


def _gain(ours: float | None, theirs: float) -> str:
    return "-" if ours is None else f"{ours:.3f} ({100 * (ours / theirs - 1):+.1f} %)"


def print_table(result: dict) -> None:
    print(f"\n{result['sequence']}: {result['frames']} frames x {result['vertices']} vertices")
    print(f"  {'bits':>4} {'bpvf':>7} {'KG %':>8}   {'tolerance, same worst error':<34} tolerance, same KG error")
    for c in result["comparisons"]:
        same = c["tolerance_at_same_worst"]
        worst = f"{_gain(same['bpvf'], c['bpvf'])} KG {same['kg_error']:.4f} r {same['ratio']:.2f}"
        print(f"  {c['bits']:>4} {c['bpvf']:7.3f} {c['kg_error']:8.4f}   {worst:<34} "
              f"{_gain(c['tolerance_bpvf_at_same_kg'], c['bpvf'])}")
    print("  tolerance curve: " + ", ".join(f"2^-{r['k']:g}: {r['bpvf']:.3f} bpvf KG {r['kg_error']:.4f} "
                                           f"r {r['ratio']:.2f}" for r in result["tolerance"]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", nargs="+", type=Path, help="inputs (default: samba and CesiumMan)")
    parser.add_argument("--bits", nargs="+", type=int, default=[8, 9, 10, 11, 12])
    parser.add_argument("--exponents", nargs="+", type=float,
                        default=[8.5, 9, 9.5, 10, 10.5, 11, 11.5, 12, 12.5, 13, 13.5],
                        help="tolerance curve: E = extent * 2^-k for these k")
    parser.add_argument("--fps", type=float, default=30.0, help="glTF sampling rate (default: 30)")
    parser.add_argument("--out", type=Path, default=PROJECT_ROOT / "bench" / "results")
    args = parser.parse_args(argv)
    results = []
    for path in args.sequence or DEFAULT_SEQUENCES:
        seq = load(path, args.fps, None)
        if seq is None:
            continue
        results.append(study(seq, sorted(args.bits), sorted(args.exponents)))
        print_table(results[-1])
        args.out.mkdir(parents=True, exist_ok=True)
        write_atomically(args.out / "tolerance.json", json.dumps(results, indent=1).encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
