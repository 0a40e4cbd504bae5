"""Candidate inter-frame predictors priced by meshseq's own residual coder.

For each sequence (12 bits, one segment) every frame is coded greedily: each candidate
predictor of the frame is priced by ``residuals_cost`` with the adaptive model in its
current state, the cheapest is coded (the model adapts), and the totals are printed as
bpvf of the inter frames (frame 0 and the stream's other chunks left out: they do not
depend on the predictor).  Candidates:

- ``1.0``: the paper's first stage against frame t-1, error-vector mode none /
  temporal / spatial (today's encoder);
- ``ref``: as 1.0 but against the best of the frames t-1 .. t-R (R = 32) of the segment;
- ``extrap``: against the linear extrapolation 2 q(t-1) - q(t-2) (second order);
- ``ref+extrap``: both of them on offer, per frame;
- ``rotation``: an upper bound for a rotation-aware first stage: each vertex predicted
  from its earlier neighbours' current positions plus its previous offset from them
  turned by their best-fit rotation (float Kabsch on >= 3 decoded neighbours, else the
  1.0 prediction); float, so only a measure of what an integer version could reach;
- ``lpc``: as 1.0 plus, from frame 3 on, a per-frame least-squares linear predictor of
  the motion per axis over six causal features (the first stage of this frame and of
  the two before it, the vertex's own motion in those two, the neighbours' mean error
  of this frame), coefficients in 1/64, as a fourth candidate;
- ``layered`` (``--layered``): the 1.0 candidates in a two-layer vertex order: an
  independent set of the vertices with three or more neighbours coded last, each
  predicted from its whole ring (at most 8), the others first from their earlier
  neighbours outside the set; uniform weights in both orders, so only the order differs.

    python3 -m bench.predictors                 # samba, the moving glTF samples, a cycle clip
    python3 -m bench.predictors --cycle         # the cycle test with the real encoder
    python3 -m bench.predictors --ablations     # whole-stream bpvf of the encoder's variants
    python3 -m bench.predictors --layered       # the two-layer order against the traversal order

``--cycle`` codes a 30-frame samba clip, the clip played four times in a row, and the
same four plays with Gaussian noise (standard deviation one grid step, and a quarter of
one) added to the last three, with the current encoder and the 1.0 one (``references=1,
extrapolation=False, low_rank=False, residual_coding="plain", rotation=False``), and prints whole-stream
sizes and their ratios to the one clip.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import meshseq_format as msq
from meshseq_format.weight_search import choose_weights, uniform_fixed
from meshseq_format.connectivity_encoder import encode_connectivity
from meshseq_format.inter import first_stage, mode_residuals, spatial_error_prediction
from meshseq_format.quantize import Grid
from meshseq_format.rangecoder import BitEncoder
from meshseq_format.residuals import ADAPTIVE, INTER, SECTION_8, ResidualModel, encode_residuals, residuals_cost
from meshseq_format.topology import build_topology

from .rd import DATA, GLTF, MESHSEQ_VARIANTS, PROJECT_ROOT, SAMBA, load

LION = DATA / "seq" / "lion-poses" / "lion-poses.tgz"

REFERENCES = 32
SHORTLIST = 3
#: Fraction bits of the ``lpc`` candidate's coefficients.
LPC_FRACTION = 64


def rank_grid(seq, bits: int):
    grid = Grid.for_frame(seq.positions[0], bits)
    _payload, conn = encode_connectivity(seq.faces, seq.n_vertices, False)
    topo = build_topology(conn.faces, conn.order)
    q = np.stack([grid.quantize(f[conn.order]) for f in seq.positions])
    return q, topo


def rotation_prediction(q_prev: np.ndarray, q_cur: np.ndarray, topo, base_pred: np.ndarray) -> np.ndarray:
    """Float upper bound: q_cur[j] predicted by turning j's previous offset from its
    earlier neighbours' centroid by their best-fit rotation (>= 3 neighbours)."""
    out = base_pred.astype(np.float64).copy()
    indptr, indices = topo.nbr_indptr, topo.nbr_indices
    for j in range(len(q_cur)):
        nb = indices[indptr[j]:indptr[j + 1]]
        if len(nb) < 3:
            continue
        a = q_prev[nb].astype(np.float64)
        b = q_cur[nb].astype(np.float64)
        ca, cb = a.mean(0), b.mean(0)
        h = (a - ca).T @ (b - cb)
        u, _s, vt = np.linalg.svd(h)
        d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
        rot = vt.T @ np.diag([1, 1, d]) @ u.T
        out[j] = cb + rot @ (q_prev[j] - ca)
    return np.floor(out + 0.5).astype(np.int64)


def lpc_motion(q: np.ndarray, t: int, topo, w_flat: np.ndarray) -> np.ndarray:
    """The ``lpc`` candidate's prediction of frame t's motion (t >= 3): per axis, the
    least-squares combination of six causal features, coefficients rounded to 1/64."""
    motion = [q[t - d] - q[t - d - 1] for d in range(3)]
    stage = [first_stage(m, topo, w_flat) for m in motion]
    features = np.stack([stage[0], motion[1], stage[1], motion[2], stage[2],
                         spatial_error_prediction(motion[0] - stage[0], topo)], axis=-1)
    out = np.empty_like(motion[0])
    for axis in range(3):
        a = features[:, axis, :]
        c, *_ = np.linalg.lstsq(a.astype(np.float64), motion[0][:, axis].astype(np.float64), rcond=None)
        out[:, axis] = (a @ np.round(c * LPC_FRACTION).astype(np.int64) + LPC_FRACTION // 2) // LPC_FRACTION
    return out


def price(q: np.ndarray, topo, w_flat: np.ndarray, tools: set[str], coding: int = SECTION_8) -> tuple[float, dict]:
    """Greedy coding of frames 1.. with the candidates of ``tools``; (bits, choice counts)."""
    model = ResidualModel(coding)
    enc = BitEncoder(capacity_decisions=8 * 3 * q.shape[1])
    zeros = np.zeros_like(q[0])
    prev_e, prev_r = zeros, zeros
    total = 0.0
    counts: dict[str, int] = {}
    for t in range(1, len(q)):
        bases = [("d1", q[t - 1])]
        if "ref" in tools:
            dists = [(np.abs(q[t] - q[t - d]).sum(), d) for d in range(2, min(t, REFERENCES) + 1)]
            bases += [(f"d{d}", q[t - d]) for _s, d in sorted(dists)[:SHORTLIST]]
        if "extrap" in tools and t >= 2:
            bases.append(("ext", 2 * q[t - 1] - q[t - 2]))
        options = []
        for name, base in bases:
            motion = q[t] - base
            errors = motion - first_stage(motion, topo, w_flat)
            for mode, r in enumerate(mode_residuals(errors, prev_e, topo)):
                options.append((f"{name if name in ('d1', 'ext') else 'ref'}/{mode}", errors, r))
            if "gain" in tools and name == "d1":
                for g in (1, 2, 3):
                    options.append((f"gain{g}", errors, errors - ((g * prev_e + 2) >> 2)))
        if "lpc" in tools and t >= 3:
            motion = q[t] - q[t - 1]
            options.append(("lpc", motion - first_stage(motion, topo, w_flat), motion - lpc_motion(q, t, topo, w_flat)))
        if "rotation" in tools:
            motion = q[t] - q[t - 1]
            base_pred = q[t - 1] + first_stage(motion, topo, w_flat)
            errors = q[t] - rotation_prediction(q[t - 1], q[t], topo, base_pred)
            for mode, r in enumerate(mode_residuals(errors, prev_e, topo)):
                options.append((f"rot/{mode}", errors, r))
        costs = [residuals_cost(model, INTER, r, topo.nbr_indptr, topo.nbr_indices, prev_r) for _n, _e, r in options]
        best = int(np.argmin(costs))
        name, errors, r = options[best]
        counts[name] = counts.get(name, 0) + 1
        total += costs[best]
        encode_residuals(enc, model, INTER, r, topo.nbr_indptr, topo.nbr_indices, prev_r)
        prev_e, prev_r = errors, r
    return total, counts


class _Neighbourhoods:
    """Just the neighbour lists (CSR) that ``first_stage`` and the coder read."""

    def __init__(self, indptr: list[int], indices: list[int]) -> None:
        self.nbr_indptr = np.array(indptr, dtype=np.int64)
        self.nbr_indices = np.array(indices, dtype=np.int64)


def uniform_weights(topo) -> np.ndarray:
    """The plain mean's first-stage weights (``weight_search.uniform_fixed``), aligned with
    ``topo.nbr_indices``."""
    sizes = [int(k) for k in np.diff(topo.nbr_indptr) if k > 0]
    return np.concatenate([uniform_fixed(k) for k in sizes]) if sizes else np.zeros(0, dtype=np.int64)


def layered_order(topo) -> tuple[np.ndarray, _Neighbourhoods, float]:
    """(order, neighbourhoods, share of the top layer) of the ``layered`` candidate."""
    n = len(topo.nbr_indptr) - 1
    ring = [set(topo.ring_indices[topo.ring_indptr[j]:topo.ring_indptr[j + 1]].tolist()) for j in range(n)]
    for j in range(n):
        for u in list(ring[j]):
            ring[u].add(j)  # symmetric: the ring keeps only the 8 highest ranks
    top = np.zeros(n, dtype=bool)
    for j in range(n):
        top[j] = len(ring[j]) >= 3 and not any(top[u] for u in ring[j])
    order = np.concatenate([np.nonzero(~top)[0], np.nonzero(top)[0]])
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    indptr, indices = [0], []
    for j in order:
        if top[j]:
            indices += sorted(rank[u] for u in ring[j])[-8:]
        else:
            indices += sorted(rank[u] for u in topo.nbr_indices[topo.nbr_indptr[j]:topo.nbr_indptr[j + 1]]
                              if not top[u])
        indptr.append(len(indices))
    return order, _Neighbourhoods(indptr, indices), float(top.mean())


def layered_test(bits: int, frames: int | None, only: list[str] | None) -> None:
    """The 1.0 candidates (section 16's coder) in the traversal order and the two-layer one."""
    for name, seq in sequences(frames):
        if only and name not in only:
            continue
        q, topo = rank_grid(seq, bits)
        vf = q.shape[1] * (len(q) - 1)
        plain = price(q, topo, uniform_weights(topo), set(), ADAPTIVE)[0]
        order, layers, share = layered_order(topo)
        layered = price(q[:, order], layers, uniform_weights(layers), set(), ADAPTIVE)[0]
        print(f"{name:24s} traversal {plain / vf:7.3f}  layered {layered / vf:7.3f} bpvf(inter)  "
              f"{100 * (layered / plain - 1):+6.1f} %  (top layer {100 * share:.0f} % of the vertices)", flush=True)


def sequences(frames: int | None) -> list[tuple[str, object]]:
    out = []
    for path in [SAMBA, LION, *sorted((PROJECT_ROOT / GLTF).glob("*/*.gl*"))]:
        if not Path(path).exists():
            continue
        seq = load(Path(path), 30.0, frames)
        if seq is not None:
            out.append((seq.name or Path(path).stem, seq))
    samba = next((s for n, s in out if "samba" in n.lower()), None)
    if samba is not None:
        clip = samba.positions[:30]
        out.append(("samba-30x4", msq.MeshSequence(np.concatenate([clip] * 4), samba.faces, fps=samba.fps)))
        rng = np.random.default_rng(1)
        step = float(np.ptp(clip[0], axis=0).max()) / 4095
        for suffix, sigma in (("", 1.0), ("-quarter", 0.25)):
            noisy = np.concatenate([clip] + [clip + rng.normal(0, sigma * step, clip.shape).astype(np.float32)
                                             for _ in range(3)])
            out.append((f"samba-30x4-noisy{suffix}", msq.MeshSequence(noisy, samba.faces, fps=samba.fps)))
    return out


def cycle_test(bits: int) -> None:
    """Whole-stream sizes of the clip, its four plays and its noisy four plays."""
    named = dict(sequences(None))
    clips = {"one clip (30 frames)": msq.MeshSequence(named["samba-30x4"].positions[:30], named["samba-30x4"].faces),
             "played 4x (120 frames)": named["samba-30x4"],
             "4x, noise 1 step": named["samba-30x4-noisy"],
             "4x, noise 1/4 step": named["samba-30x4-noisy-quarter"]}
    for label, options in (("1.2", msq.EncodeOptions(bits=bits)),
                           ("1.0", msq.EncodeOptions(bits=bits, **MESHSEQ_VARIANTS["meshseq-1.0"]))):
        sizes = {name: len(msq.encode(seq, options)) for name, seq in clips.items()}
        one = sizes["one clip (30 frames)"]
        for name, size in sizes.items():
            print(f"encoder {label}  {name:26s} {size:9,d} bytes  {size / one:5.2f}x the clip", flush=True)


#: Encoder variants of ``--ablations``: rd.py's, each without one tool or set of tools.
ABLATIONS = ("meshseq-1.0", "meshseq-1.1", "meshseq-no-ref", "meshseq-no-extrap", "meshseq-no-rotation",
             "meshseq-no-low-rank", "meshseq-plain-residuals")


def ablations(bits: int, only: list[str] | None) -> None:
    """Whole-stream bpvf of each sequence with the default encoder and each ablation
    variant (the % is the default's size against the variant's: the tools' gain), as a
    markdown table."""
    print("| sequence | `meshseq` | " + " | ".join(f"`{name}`" for name in ABLATIONS) + " |")
    print("|---|---|" + "---|" * len(ABLATIONS))
    for name, seq in sequences(None):
        if only and name not in only:
            continue
        bpvf = {variant: 8 * len(msq.encode(seq, msq.EncodeOptions(bits=bits, **MESHSEQ_VARIANTS[variant])))
                / (seq.n_vertices * seq.n_frames) for variant in ("meshseq", *ABLATIONS)}
        best = bpvf["meshseq"]
        print(f"| {name} | {best:.3f} | " + " | ".join(f"{bpvf[v]:.3f} ({100 * (best / bpvf[v] - 1):+.1f} %)"
                                                   for v in ABLATIONS) + " |", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bits", type=int, default=12)
    parser.add_argument("--frames", type=int, default=None, help="only the first N frames of each sequence")
    parser.add_argument("--only", nargs="*", default=None, help="sequence names to keep")
    parser.add_argument("--rotation", action="store_true", help="also price the (slow, float) rotation bound")
    parser.add_argument("--cycle", action="store_true", help="only the cycle test, with the real encoder")
    parser.add_argument("--ablations", action="store_true", help="only the encoder variants' whole-stream bpvf")
    parser.add_argument("--layered", action="store_true", help="only the two-layer vertex order against the traversal")
    parser.add_argument("--adaptive", action="store_true",
                        help="price with section 16's residual coding (default: section 8's)")
    args = parser.parse_args(argv)
    if args.cycle:
        cycle_test(args.bits)
        return 0
    if args.ablations:
        ablations(args.bits, args.only)
        return 0
    if args.layered:
        layered_test(args.bits, args.frames, args.only)
        return 0
    variants = {"1.0": set(), "ref": {"ref"}, "extrap": {"extrap"}, "ref+extrap": {"ref", "extrap"},
                "gain": {"gain"}, "lpc": {"lpc"}}
    if args.rotation:
        variants["rotation"] = {"rotation"}
    for name, seq in sequences(args.frames):
        if args.only and name not in args.only:
            continue
        q, topo = rank_grid(seq, args.bits)
        w_flat = choose_weights(q, topo, "auto").per_neighbour(topo)
        vf = q.shape[1] * (len(q) - 1)
        base = None
        for variant, tools in variants.items():
            t0 = time.perf_counter()
            bits, counts = price(q, topo, w_flat, tools, ADAPTIVE if args.adaptive else SECTION_8)
            base = bits if base is None else base
            print(f"{name:24s} {variant:11s} {bits / vf:7.3f} bpvf(inter)  {100 * (bits / base - 1):+6.1f} %  "
                  f"{time.perf_counter() - t0:5.1f} s  {dict(sorted(counts.items()))}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
