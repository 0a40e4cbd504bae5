"""Why Lagrange weights can code larger than uniform ones: prediction error against coded size.

For each sequence, on meshseq's grid and coding order, every first-stage weight mode
("lagrange", "uniform", "fitted", as ``EncodeOptions.weights``) is applied to all
frames' motion vectors.  Printed per mode: the mean square error vector component (the
quantity the paper's Lagrange weights minimise under its alpha/beta/gamma model), the
order-0 entropy of the error components, and the bits meshseq's context-modelled coder
spends on the error vectors of ``--samples`` evenly spaced frames (first stage only,
without the previous frame's residuals as context), plus the model's alpha, beta, gamma.

    python3 -m bench.weights [--sequence PATH ...] [--bits 12] [--samples 20]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import meshseq_converters
from meshseq_format.connectivity_encoder import encode_connectivity
from meshseq_format.errors import MeshseqError
from meshseq_format.inter import first_stage
from meshseq_format.weight_search import MotionStatistics
from meshseq_format.model import MeshSequence
from meshseq_format.quantize import Grid
from meshseq_format.residuals import INTER, ResidualModel, residuals_cost
from meshseq_format.topology import build_topology

from .rd import PROJECT_ROOT, SAMBA

MODES = ("lagrange", "uniform", "fitted")


def study(seq: MeshSequence, bits: int, samples: int) -> dict:
    """alpha/beta/gamma and, per weight mode, mse, entropy (bits per component) and coded bits."""
    grid = Grid.for_frame(seq.positions[0], bits)
    _, connectivity = encode_connectivity(seq.faces, seq.n_vertices, keep_face_order=False)
    topo = build_topology(connectivity.faces, connectivity.order)
    motion = np.diff(grid.quantize(seq.positions)[:, connectivity.order], axis=0)
    statistics = MotionStatistics(motion, topo)
    sampled = np.unique(np.linspace(0, len(motion) - 1, min(samples, len(motion))).round().astype(np.int64))
    zeros = np.zeros_like(motion[0])
    out = {"moments": statistics.moments, "sampled_frames": len(sampled), "modes": {}}
    for mode in MODES:
        w_flat = statistics.table(mode).per_neighbour(topo)
        errors = np.stack([m - first_stage(m, topo, w_flat) for m in motion])
        _, counts = np.unique(errors, return_counts=True)
        p = counts / counts.sum()
        coded = sum(residuals_cost(ResidualModel(), INTER, errors[i], topo.nbr_indptr, topo.nbr_indices, zeros)
                    for i in sampled)
        out["modes"][mode] = {"mse": float(np.mean(errors.astype(np.float64) ** 2)),
                              "entropy": float(-(p * np.log2(p)).sum()), "coded_bits": coded}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", nargs="+", metavar="PATH", default=[str(SAMBA)],
                        help="inputs, relative to the project root or absolute (default: samba)")
    parser.add_argument("--bits", type=int, default=12, help="grid bits (default: 12)")
    parser.add_argument("--samples", type=int, default=20, help="frames coded per mode (default: 20)")
    args = parser.parse_args(argv)
    for name in args.sequence:
        path = Path(name) if Path(name).is_absolute() else PROJECT_ROOT / name
        try:
            seq = meshseq_converters.load(str(path))
        except MeshseqError as err:
            print(f"weights: error: {err}", file=sys.stderr)
            return 1
        if seq.n_frames < 2:
            print(f"{path.name}: one frame, nothing to predict", file=sys.stderr)
            continue
        result = study(seq, args.bits, args.samples)
        moments = result["moments"]
        print(f"{seq.name or path.name} at {args.bits} bits: alpha {moments['alpha']:.1f}, "
              f"beta {moments['beta']:.1f}, gamma {moments['gamma']:.1f}; "
              f"coded bits over {result['sampled_frames']} frames")
        uniform = result["modes"]["uniform"]
        for mode, r in result["modes"].items():
            print(f"  {mode:<9} mean square {r['mse']:9.3f} ({100 * (r['mse'] / uniform['mse'] - 1):+5.1f} %)  "
                  f"entropy {r['entropy']:.3f} ({100 * (r['entropy'] / uniform['entropy'] - 1):+5.1f} %)  "
                  f"coded {r['coded_bits']:11.0f} bits ({100 * (r['coded_bits'] / uniform['coded_bits'] - 1):+5.1f} %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
