"""meshseq against xz on deltas and PCA at equal SNR, and where meshseq's bytes go.

For every sequence at ``--bits`` N: meshseq's whole stream, the same sequence without
its name and sub-meshes (no META chunk: what the baselines store), ``xz-deltas`` and
PCA at equal SNR (as ``bench.report``: the smallest basis whose SNR reaches meshseq's,
else the most accurate one against meshseq's bpvf interpolated at its SNR between the
bit depths below N that bracket it), the winner and by how much; then meshseq's
stream split into its parts (``breakdown``).  Methods as in bench/README.md.

    python3 -m bench.small                                # every glTF sample, samba, lion-poses
    python3 -m bench.small --sequence x.glb --bits 10 12
"""

from __future__ import annotations

import argparse
import sys

import meshseq_format as msq
from meshseq_format import container
from meshseq_format.bytesio import ByteWriter
from meshseq_format.errors import MeshseqError
from meshseq_format.model import MeshSequence

from . import rd
from .report import bpvf_at_snr, pca_match

LION = rd.DATA / "seq" / "lion-poses" / "lion-poses.tgz"
PCA_K = (2, 4, 8, 16, 32, 64)


def _varuint_size(value: int) -> int:
    w = ByteWriter()
    w.varuint(value)
    return len(w.getvalue())


def breakdown(stream: bytes, key_frame_stream: bytes) -> dict[str, int]:
    """The bytes of ``stream`` by what they carry, summing to its length: ``container``
    (header, chunk table, CRCs), each non-SEGM chunk's payload by type, ``frame modes``
    (each SEGM's first frame, frame count, mode bytes and reference distances),
    ``key frames`` (the range-coded bytes of ``key_frame_stream``, the same sequence's
    frame 0 alone: its key-frame residuals, connectivity excluded) and ``inter
    frames`` (the rest of the range-coded bytes)."""
    info = msq.inspect(stream)
    parts = {"container": container.HEADER_SIZE + container.ENTRY_SIZE * len(info["chunks"]) + 4}
    segments = msq.StreamDecoder(stream).segment_starts + [info["frames"]]
    distances = info["bases"]["reference"] if info["bases"] else 0
    coded = 0
    for chunk in info["chunks"]:
        if chunk["type"] != "SEGM":
            parts[chunk["type"]] = parts.get(chunk["type"], 0) + chunk["length"]
            continue
        coded += chunk["length"]
    headers = sum(_varuint_size(start) + _varuint_size(stop - start) + stop - start - 1
                  for start, stop in zip(segments, segments[1:])) + distances
    parts["frame modes"] = headers
    key = msq.inspect(key_frame_stream)["chunks"][-1]["length"] - 2   # first frame 0, count 1: one byte each
    parts["key frames"] = key
    parts["inter frames"] = coded - headers - key
    return parts


def _bare(seq: MeshSequence) -> MeshSequence:
    return MeshSequence(seq.positions, seq.faces, fps=seq.fps)


def compare(seq: MeshSequence, bits: int) -> dict:
    """meshseq, meshseq without META, xz-deltas and PCA at equal SNR on ``seq`` at ``bits``."""
    by_name = {m.name: m for m in rd.methods(7, list(PCA_K), seq.fps)}
    ours = rd.measure(by_name["meshseq"], seq, bits, 1, False)
    rows = [ours]
    bare = rd.measure(by_name["meshseq"], _bare(seq), bits, 1, False)
    xz = rd.measure(by_name["xz-deltas"], seq, bits, 1, False)
    rank = rd.pca.rank(seq, bits)
    for k in PCA_K:
        row = rd.measure(by_name[f"pca-k{k}"], seq, bits, 1, False)
        rows.append({**row, "k": min(k, rank)})
        if k >= rank:
            break
    pca = pca_match(rows, bits, ours["snr_db"])
    reference = ours["bpvf"]
    if pca["snr_db"] < ours["snr_db"] - 1e-9:   # meshseq's bpvf at the PCA's SNR, from fewer bits
        for b in range(bits - 1, 5, -1):
            rows.append(rd.measure(by_name["meshseq"], seq, b, 1, False))
            if rows[-1]["snr_db"] <= pca["snr_db"]:
                break
        reference = bpvf_at_snr(rows, "meshseq", pca["snr_db"])
    stream = msq.encode(seq, msq.EncodeOptions(bits=bits))
    key = msq.encode(rd._first_frames(seq, 1), msq.EncodeOptions(bits=bits))
    return {"name": seq.name, "frames": seq.n_frames, "vertices": seq.n_vertices, "meshseq": ours,
            "bare": bare, "xz": xz, "pca": pca, "pca_reference": reference,
            "breakdown": breakdown(stream, key)}


def _ratio(other: float | None, ours: float | None) -> str:
    return f"{other / ours:.2f}×" if other and ours else "—"


def table(results: list[dict]) -> str:
    """Markdown: one row per sequence (ratios are the baseline's bpvf over meshseq's:
    below 1 the baseline wins), then the breakdown of meshseq's bytes."""
    lines = ["| sequence | frames × vertices | meshseq bpvf (bytes) | without META | xz-deltas bpvf (×) | "
             "PCA at equal SNR: k, bpvf, dB (× meshseq there) | smallest |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        ours, bare, xz, pca = r["meshseq"], r["bare"], r["xz"], r["pca"]
        best = min((ours["bpvf"], "meshseq"), (xz["bpvf"], "xz-deltas"),
                   (pca["bpvf"] * ours["bpvf"] / r["pca_reference"] if r["pca_reference"] else float("inf"),
                    f"PCA k={pca['k']}"))[1]
        lines.append(f"| {r['name']} | {r['frames']} × {r['vertices']:,} | {ours['bpvf']:.3f} ({ours['bytes']:,}) | "
                     f"{bare['bpvf']:.3f} ({bare['bytes']:,}) | "
                     f"{xz['bpvf']:.3f} ({_ratio(xz['bpvf'], ours['bpvf'])}) | "
                     f"{pca['k']}, {pca['bpvf']:.3f}, {pca['snr_db']:.2f} "
                     f"({_ratio(pca['bpvf'], r['pca_reference'])}) | {best} |")
    order = ["container", "HEAD", "CONN", "PRED", "FIDX", "TOOL", "SHAP", "META", "frame modes", "key frames",
             "inter frames"]
    found = {k for r in results for k in r["breakdown"]}
    names = [n for n in order if n in found] + sorted(found - set(order))
    lines += ["", "| sequence | bytes | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for r in results:
        total = r["meshseq"]["bytes"]
        cells = [f"{r['breakdown'][n]:,} ({100 * r['breakdown'][n] / total:.0f} %)" if n in r["breakdown"] else "—"
                 for n in names]
        lines.append(f"| {r['name']} | {total:,} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", nargs="+", metavar="PATH",
                        help="inputs, relative to the project root or absolute (default: every glTF sample of "
                             "../shared/data/gltf, samba and lion-poses)")
    parser.add_argument("--bits", type=int, default=12, help="quantisation bits (default: 12)")
    parser.add_argument("--fps", type=float, default=30.0, help="sampling rate of glTF inputs (default: 30)")
    args = parser.parse_args(argv)
    paths = rd.sequence_paths(args.sequence, [*rd.default_sequences()[1:], rd.SAMBA, LION])
    absent = rd.missing_data(paths, "small")
    if absent is not None:
        return absent
    results = []
    for path in paths:
        try:
            seq = rd.load(path, args.fps, None)
        except MeshseqError as err:
            print(f"small: error: {err}", file=sys.stderr)
            return 1
        if seq is None:
            print(f"{path.name}: not animated; skipped", file=sys.stderr)
            continue
        print(f"{seq.name}: {seq.n_frames} x {seq.n_vertices:,}", file=sys.stderr)
        results.append(compare(seq, args.bits))
    print(table(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
