"""Plots and a markdown report from bench/rd.py's results.

Reads every ``rd-*.json`` in ``--results`` and writes there, per sequence,
``rd-<name>-snr.png`` (bpvf against the paper's SNR) and ``rd-<name>-kg.png`` (bpvf
against the Karni-Gotsman error), like the paper's Fig. 9 with every method; one
``ablations.png`` (what error-vector prediction, the paper's thresholds, Lagrange
weights and key frames change, per sequence and bit depth); and ``report.md``.

    python3 -m bench.report [--results bench/results] [--headline-bits 12]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
from matplotlib.ticker import FuncFormatter  # noqa: E402

from meshseq_format.bytesio import write_atomically  # noqa: E402

PROJECT_ROOT = Path(__file__).resolve().parent.parent

#: Baselines the README headline sets against meshseq, in order.
HEADLINE = ("draco", "gltfpack-cc", "xz-deltas", "pca", "elp")
#: Ablations: (label, method, reference): saving of ``method`` against ``reference``, in %.
ABLATIONS = (
    ("error-vector prediction (cost) vs first stage only", "meshseq", "meshseq-no-evp"),
    ("error-vector prediction by the paper's thresholds vs first stage only", "meshseq-thresholds",
     "meshseq-no-evp"),
    ("Lagrange weights vs uniform (both with EVP)", "meshseq-lagrange", "meshseq-uniform"),
    ("weights=auto vs Lagrange", "meshseq", "meshseq-lagrange"),
    ("key frame every 30 frames vs none", "meshseq-key30", "meshseq"),
    ("spec 1.1 and 1.2 tools vs the 1.0 encoder", "meshseq", "meshseq-1.0"),
    ("spec 1.2 tools vs the 1.1 encoder", "meshseq", "meshseq-1.1"),
    ("adaptive residual coding (1.2) vs section 8's", "meshseq", "meshseq-plain-residuals"),
    ("rotation-aware first stage vs none (1.2)", "meshseq", "meshseq-no-rotation"),
    ("reference frames vs none (1.1)", "meshseq", "meshseq-no-ref"),
    ("motion extrapolation vs none (1.1)", "meshseq", "meshseq-no-extrap"),
    ("low-rank base vs none (1.2)", "meshseq", "meshseq-no-low-rank"),
)
STYLE = {"meshseq": dict(color="black", linewidth=2.2, marker="o", zorder=5)}


def load_results(folder: Path) -> list[dict]:
    """Every rd-*.json in ``folder``, sorted by sequence name."""
    return sorted((json.loads(p.read_text()) for p in folder.glob("rd-*.json")), key=lambda r: r["sequence"])


def _by_method(rows: list[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in rows:
        out.setdefault(r["method"], []).append(r)
    return out


def _pareto(rows: list[dict], key: str, larger_is_better: bool) -> list[dict]:
    """The rows no other row beats in both bpvf and ``key``, by bpvf."""
    front, best = [], -math.inf
    for r in sorted(rows, key=lambda r: (r["bpvf"], -r[key] if larger_is_better else r[key])):
        value = r[key] if larger_is_better else -r[key]
        if value is not None and value > best:
            front.append(r)
            best = value
    return front


def _finite(rows: list[dict], key: str) -> list[dict]:
    return [r for r in rows if r[key] is not None and math.isfinite(r[key]) and r[key] > 0]


def _tick(value: float, _position) -> str:
    """Log-axis labels at 1, 2 and 5 times powers of ten only, so they do not overlap."""
    text = f"{value:g}"
    return text if text.lstrip("0.")[:1] in ("1", "2", "5") else ""


def rd_plot(result: dict, key: str, label: str, path: Path) -> None:
    """bpvf against ``key`` for every method of one sequence; PCA as its points over
    (bits, k) and their Pareto front."""
    larger = key == "snr_db"
    methods = _by_method(_finite(result["rows"], key))
    pca_rows = [r for name, rows in methods.items() if name.startswith("pca") for r in rows]
    fig, ax = plt.subplots(figsize=(8, 5.5))
    colours = plt.get_cmap("tab20").colors
    for i, (name, rows) in enumerate(n for n in methods.items() if not n[0].startswith("pca")):
        rows = sorted(rows, key=lambda r: r["bits"])
        style = STYLE.get(name, dict(marker=".", linewidth=1, color=colours[i % len(colours)],
                                     linestyle="--" if name.startswith("meshseq-") else "-"))
        ax.plot([r["bpvf"] for r in rows], [r[key] for r in rows], label=name, **style)
    if pca_rows:
        ax.scatter([r["bpvf"] for r in pca_rows], [r[key] for r in pca_rows], s=8, color="darkgoldenrod", alpha=0.5)
        front = _pareto(pca_rows, key, larger)
        ax.plot([r["bpvf"] for r in front], [r[key] for r in front], "--", color="darkgoldenrod",
                label="pca (front over bits, k)")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(_tick))
    ax.xaxis.set_minor_formatter(FuncFormatter(_tick))
    if not larger:
        ax.set_yscale("log")
    ax.set_xlabel("bits per vertex per frame (everything counted)")
    ax.set_ylabel(label)
    ax.set_title(f"{result['sequence']}: {result['frames']} frames x {result['vertices']:,} vertices")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def saving(rows: list[dict], method: str, reference: str, bits: int) -> float | None:
    """100 (1 - bpvf(method) / bpvf(reference)) at ``bits``, or None if either is missing."""
    a = [r for r in rows if r["method"] == method and r["bits"] == bits]
    b = [r for r in rows if r["method"] == reference and r["bits"] == bits]
    return 100.0 * (1 - a[0]["bpvf"] / b[0]["bpvf"]) if a and b else None


def ablation_plot(results: list[dict], path: Path) -> None:
    fig, axes = plt.subplots(1, len(ABLATIONS), figsize=(4.2 * len(ABLATIONS), 4), sharex=True)
    for ax, (label, method, reference) in zip(axes, ABLATIONS):
        for result in results:
            bits = sorted({r["bits"] for r in result["rows"]})
            points = [(b, saving(result["rows"], method, reference, b)) for b in bits]
            points = [(b, s) for b, s in points if s is not None]
            if points:
                ax.plot(*zip(*points), marker=".", label=result["sequence"])
        ax.axhline(0, color="black", linewidth=0.8)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("bits")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("bpvf saving, % (> 0: the first helps)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def pca_match(rows: list[dict], bits: int, snr: float) -> dict | None:
    """The smallest PCA stream at ``bits`` whose SNR reaches ``snr``, else the best one."""
    pca = [r for r in rows if r["method"].startswith("pca") and r["bits"] == bits]
    if not pca:
        return None
    good = [r for r in pca if r["snr_db"] is None or r["snr_db"] >= snr - 1e-9]
    return min(good, key=lambda r: r["bpvf"]) if good else max(pca, key=lambda r: r["snr_db"])


def bpvf_at_snr(rows: list[dict], method: str, snr: float) -> float | None:
    """``method``'s bpvf at ``snr``, interpolated linearly between its bit depths
    (None outside the measured range)."""
    curve = sorted((r["snr_db"], r["bpvf"]) for r in rows if r["method"] == method and r["snr_db"] is not None)
    for (s0, b0), (s1, b1) in zip(curve, curve[1:]):
        if s0 <= snr <= s1:
            return b0 + (b1 - b0) * (snr - s0) / (s1 - s0) if s1 > s0 else b0
    return None


def headline(result: dict, bits: int) -> dict[str, dict]:
    """At ``bits``: each HEADLINE baseline's row and its bpvf / meshseq's.  For PCA,
    lossy through k, the ratio is at equal SNR: the PCA stream that reaches meshseq's
    SNR, or else its best one against meshseq's bpvf interpolated at that SNR.  Other
    baselines less accurate than meshseq at these bits also get ``equal_snr_ratio``."""
    rows = result["rows"]
    ours = next((r for r in rows if r["method"] == "meshseq" and r["bits"] == bits), None)
    if ours is None:
        return {}
    out = {}
    for name in HEADLINE:
        if name == "pca":
            row = pca_match(rows, bits, ours["snr_db"] if ours["snr_db"] is not None else math.inf)
            if row is None:
                continue
            reference = ours["bpvf"]
            if row["snr_db"] is not None and ours["snr_db"] is not None and row["snr_db"] < ours["snr_db"]:
                reference = bpvf_at_snr(rows, "meshseq", row["snr_db"])
            if reference:
                out[name] = {"row": row, "ratio": row["bpvf"] / reference, "reference": reference}
            continue
        row = next((r for r in rows if r["method"] == name and r["bits"] == bits), None)
        if row:
            out[name] = {"row": row, "ratio": row["bpvf"] / ours["bpvf"], "reference": ours["bpvf"]}
            if row["snr_db"] is not None and ours["snr_db"] is not None and row["snr_db"] < ours["snr_db"] - 0.1:
                at = bpvf_at_snr(rows, "meshseq", row["snr_db"])
                out[name]["equal_snr_ratio"] = row["bpvf"] / at if at else None
    return out


def _fmt(value, spec: str) -> str:
    if value is None:
        return "–"
    if isinstance(value, float) and not math.isfinite(value):
        return "∞"
    return format(value, spec)


def markdown(results: list[dict], bits: int) -> str:
    lines = ["# Rate–distortion report", "",
             f"Generated by `bench/report.py` from `bench/rd.py`'s results.  Ratios are bpvf of the "
             f"other method divided by meshseq's at {bits} bits (> 1: meshseq is smaller).  Sizes and errors "
             "are deterministic (the same input and tool versions give the same bytes), so rows of different "
             "runs compare; speeds compare only between methods measured in the same run (bench/README.md, "
             "'The committed results', says which were).  "
             "PCA, lossy through its basis size k, is compared at equal SNR: the smallest k at that grid "
             "whose SNR reaches meshseq's, or else the k with the best SNR against meshseq's bpvf "
             "interpolated (between bit depths) at that SNR; a baseline whose SNR at those bits is lower "
             "than meshseq's (gltfpack quantises base positions and morph deltas separately) also gets "
             "its ratio at equal SNR.  Speeds are wall time on a shared 2-core machine (other jobs "
             "running), so they are rough.  Peak memory is Python-tracked "
             "(tracemalloc: Python objects and numpy "
             "arrays, not DracoPy's native buffers, arrays made inside numba kernels or a child process "
             "(meshopt, gltfpack)); empty where not measured.", "",
             "## Headline", "",
             "| sequence | meshseq bpvf | " + " | ".join(HEADLINE) + " |",
             "|---|---|" + "---|" * len(HEADLINE)]
    for result in results:
        head = headline(result, bits)
        ours = next((r for r in result["rows"] if r["method"] == "meshseq" and r["bits"] == bits), None)
        if ours is None:
            continue
        cells = []
        for name in HEADLINE:
            if name not in head:
                cells.append("–")
                continue
            row, ratio = head[name]["row"], head[name]["ratio"]
            if "k" in row:
                cells.append(f"{row['bpvf']:.2f} ({ratio:.2f}×; k={row['k']}, {row['snr_db']:.1f} dB, "
                             f"meshseq {head[name]['reference']:.2f} there)")
            elif "equal_snr_ratio" in head[name]:
                cells.append(f"{row['bpvf']:.2f} ({ratio:.2f}×; {row['snr_db']:.1f} dB: "
                             f"{_fmt(head[name]['equal_snr_ratio'], '.2f')}× at equal SNR)")
            else:
                cells.append(f"{row['bpvf']:.2f} ({ratio:.2f}×)")
        lines.append(f"| {result['sequence']} | **{ours['bpvf']:.2f}** | " + " | ".join(cells) + " |")

    lines += ["", "## Ablations (bpvf saving in %, > 0: the first of the pair is smaller)", ""]
    all_bits = sorted({r["bits"] for res in results for r in res["rows"]})
    for label, method, reference in ABLATIONS:
        lines += [f"**{label}**", "", "| sequence | " + " | ".join(f"{b}" for b in all_bits) + " |",
                  "|---|" + "---|" * len(all_bits)]
        for result in results:
            cells = [_fmt(saving(result["rows"], method, reference, b), "+.1f") for b in all_bits]
            lines.append(f"| {result['sequence']} | " + " | ".join(cells) + " |")
        lines.append("")

    for result in results:
        lines += [f"## {result['sequence']} at {bits} bits", "",
                  f"`{result['source']}`: {result['frames']} frames × {result['vertices']:,} vertices, "
                  f"{result['faces']:,} faces.  Plots: `rd-{result['sequence']}-snr.png`, "
                  f"`rd-{result['sequence']}-kg.png`.", "",
                  "| method | bytes | bpvf | bpvf w/o frame 0 | SNR dB | KG % | max err / diag | "
                  "RMS err / diag | lossless on grid | enc Mvf/s | dec Mvf/s | enc MiB | dec MiB |",
                  "|---|" + "---|" * 12]
        for r in sorted((r for r in result["rows"] if r["bits"] == bits), key=lambda r: r["bpvf"]):
            name = r["method"]
            lines.append(
                f"| {name} | {r['bytes']:,} | {r['bpvf']:.3f} | {_fmt(r['bpvf_without_frame0'], '.3f')} | "
                f"{_fmt(r['snr_db'], '.2f')} | {_fmt(r['kg_error'], '.4f')} | {r['max_error_rel']:.2e} | "
                f"{r['rms_error_rel']:.2e} | {'yes' if r['lossless_on_grid'] else 'no'} | "
                f"{r['encode_vfps'] / 1e6:.3f} | {r['decode_vfps'] / 1e6:.3f} | "
                f"{_fmt(r['encode_peak_mib'], '.1f')} | {_fmt(r['decode_peak_mib'], '.1f')} |")
        if result["notes"]:
            lines += [""] + [f"- {note}" for note in result["notes"]]
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", default="bench/results", metavar="DIR",
                        help="folder of rd-*.json, relative to the project root (default: %(default)s)")
    parser.add_argument("--headline-bits", type=int, default=12, metavar="N",
                        help="bit depth of the headline ratios and per-sequence tables (default: 12)")
    args = parser.parse_args(argv)
    folder = Path(args.results) if Path(args.results).is_absolute() else PROJECT_ROOT / args.results
    results = load_results(folder) if folder.is_dir() else []
    if not results:
        print(f"report: error: no rd-*.json in {folder} (run python3 -m bench.rd first)", file=sys.stderr)
        return 1
    for result in results:
        rd_plot(result, "snr_db", "SNR, dB (paper eq. 17)", folder / f"rd-{result['sequence']}-snr.png")
        rd_plot(result, "kg_error", "Karni–Gotsman error, %", folder / f"rd-{result['sequence']}-kg.png")
    ablation_plot(results, folder / "ablations.png")
    write_atomically(str(folder / "report.md"), (markdown(results, args.headline_bits) + "\n").encode())
    print(f"report: {len(results)} sequences -> {folder / 'report.md'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
