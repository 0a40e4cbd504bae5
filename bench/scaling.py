"""How encode and decode time and memory grow with the vertex count and the frame count.

Synthetic input: ``meshseq.demo.demo_sequence`` (the curling tentacle) at
resolutions giving about 1k to 1M vertices, and at one resolution with a growing
number of frames.  Each measurement runs in a fresh child process so that its peak
resident set size (``ru_maxrss``) belongs to that measurement alone:

- ``encode``: build the sequence, then ``meshseq_format.encode`` it (12 bits, default
  options) and write the stream; reports the peak RSS after building (the input held
  in memory) and after encoding;
- ``decode``: stream the frames of that file with ``meshseq_format.iter_frames``
  (one frame alive at a time, as a player would);
- ``baseline``: import meshseq and run the (cached) numba kernels on a tiny input, the
  fixed cost every process pays; the other jobs do the same before their clock starts.

Growth is the least-squares slope of log(time) and log(memory above the baseline)
against log(size); 1.0 is linear.  From the decode fit the report extrapolates the
largest vertex count whose streaming decode fits in a given memory budget.

    python3 -m bench.scaling                       # the default study (a few minutes)
    python3 -m bench.scaling --resolutions 18 36 --frame-counts 10 20 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PROJECT_ROOT = Path(__file__).resolve().parent.parent
# Resolutions of the demo tentacle: about 1k, 4k, 16k, 64k, 256k and 1M vertices.
DEFAULT_RESOLUTIONS = (18, 36, 73, 146, 292, 577)
DEFAULT_FRAMES = 20
DEFAULT_FRAME_COUNTS = (25, 50, 100, 200, 400)
DEFAULT_FRAME_RESOLUTION = 58  # about 10k vertices
GIB = 1024 ** 3


def _peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def _child(job: str, resolution: int, frames: int, path: str) -> dict:
    """One measurement, run inside a fresh process."""
    import meshseq_format as msq
    from meshseq.demo import demo_sequence

    msq.decode(msq.encode(demo_sequence(frames=3, resolution=4)))  # load the cached kernels before timing
    if job == "baseline":
        return {"rss": _peak_rss_bytes()}
    if job == "encode":
        seq = demo_sequence(frames=frames, resolution=resolution)
        held = _peak_rss_bytes()
        start = time.perf_counter()
        data = msq.encode(seq)
        seconds = time.perf_counter() - start
        Path(path).write_bytes(data)
        return {"vertices": seq.n_vertices, "faces": seq.n_faces, "frames": seq.n_frames, "bytes": len(data),
                "seconds": seconds, "rss_input": held, "rss": _peak_rss_bytes()}
    start = time.perf_counter()
    checksum = 0.0
    for frame in msq.iter_frames(path):
        checksum += float(frame[0, 0])
    return {"seconds": time.perf_counter() - start, "rss": _peak_rss_bytes(), "checksum": checksum}


def _run_child(job: str, resolution: int, frames: int, path: str) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(PROJECT_ROOT), os.environ.get("PYTHONPATH")])))
    out = subprocess.run([sys.executable, __file__, "--child", job, str(resolution), str(frames), path],
                         capture_output=True, text=True, env=env, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{job} child failed for resolution {resolution}, {frames} frames:\n{out.stderr}")
    return json.loads(out.stdout)


def measure(resolution: int, frames: int, baseline_rss: int, workdir: str) -> dict:
    """Encode then stream-decode one synthetic sequence, each in its own process."""
    path = os.path.join(workdir, f"r{resolution}-t{frames}.msq")
    enc = _run_child("encode", resolution, frames, path)
    dec = _run_child("decode", resolution, frames, path)
    os.unlink(path)
    vertex_frames = enc["vertices"] * enc["frames"]
    row = {
        "resolution": resolution, "vertices": enc["vertices"], "faces": enc["faces"], "frames": enc["frames"],
        "bpvf": 8 * enc["bytes"] / vertex_frames,
        "encode_s": enc["seconds"], "decode_s": dec["seconds"],
        "encode_vf_per_s": vertex_frames / enc["seconds"], "decode_vf_per_s": vertex_frames / dec["seconds"],
        "encode_rss": enc["rss"], "input_rss": enc["rss_input"], "decode_rss": dec["rss"],
        "encode_extra": max(enc["rss"] - baseline_rss, 0), "decode_extra": max(dec["rss"] - baseline_rss, 0),
    }
    print(f"  V={row['vertices']:>9,} T={row['frames']:>4}  encode {row['encode_s']:7.2f} s "
          f"({row['encode_vf_per_s'] / 1e6:.2f} M vf/s, peak {row['encode_rss'] / 2**20:7.0f} MiB)  "
          f"decode {row['decode_s']:7.2f} s ({row['decode_vf_per_s'] / 1e6:.2f} M vf/s, "
          f"peak {row['decode_rss'] / 2**20:7.0f} MiB)  {row['bpvf']:.3f} bpvf", flush=True)
    return row


def loglog_slope(sizes: list[float], values: list[float]) -> float:
    """Least-squares slope of log(value) against log(size)."""
    x, y = np.log(np.asarray(sizes, float)), np.log(np.maximum(np.asarray(values, float), 1e-12))
    return float(np.polyfit(x, y, 1)[0])


def _linear_fit(sizes: list[float], values: list[float]) -> tuple[float, float]:
    slope, intercept = np.polyfit(np.asarray(sizes, float), np.asarray(values, float), 1)
    return float(slope), float(intercept)


def summarise(by_vertices: list[dict], by_frames: list[dict], baseline_rss: int, budget: int) -> dict:
    """Growth exponents, per-vertex memory and the extrapolated capacity."""
    vertices = [r["vertices"] for r in by_vertices]
    frames = [r["frames"] for r in by_frames]
    decode_per_vertex, decode_fixed = _linear_fit(vertices, [r["decode_rss"] for r in by_vertices])
    # Encoder peak = fixed + per vertex (connectivity, topology, statistics) + per vertex-frame
    # (the sequence and its grid coordinates), fitted over both sweeps.
    rows = by_vertices + by_frames
    design = np.array([[1.0, r["vertices"], r["vertices"] * r["frames"]] for r in rows])
    encode_fixed, encode_per_vertex, encode_per_vf = np.linalg.lstsq(
        design, np.array([r["encode_rss"] for r in rows], float), rcond=None)[0]
    million_frames = (budget - encode_fixed - encode_per_vertex * 1e6) / (encode_per_vf * 1e6)
    big = [r for r in by_vertices if r["vertices"] >= 10_000] or by_vertices
    return {
        "baseline_rss": baseline_rss,
        "vertex_growth": {
            "encode_time": loglog_slope([r["vertices"] for r in big], [r["encode_s"] for r in big]),
            "decode_time": loglog_slope([r["vertices"] for r in big], [r["decode_s"] for r in big]),
            "encode_memory": loglog_slope([r["vertices"] for r in big], [r["encode_extra"] for r in big]),
            "decode_memory": loglog_slope([r["vertices"] for r in big], [r["decode_extra"] for r in big]),
        },
        "frame_growth": {
            "encode_time": loglog_slope(frames, [r["encode_s"] for r in by_frames]),
            "decode_time": loglog_slope(frames, [r["decode_s"] for r in by_frames]),
            "encode_memory": loglog_slope(frames, [r["encode_extra"] for r in by_frames]),
            "decode_memory_MiB": [round(r["decode_rss"] / 2**20) for r in by_frames],
        },
        "decode_bytes_per_vertex": decode_per_vertex,
        "encode_bytes_per_vertex": float(encode_per_vertex),
        "encode_bytes_per_vertex_frame": float(encode_per_vf),
        "budget_bytes": budget,
        "max_vertices_streaming_decode": int((budget - decode_fixed) / decode_per_vertex),
        "max_frames_encode_1M_vertices": int(million_frames),
    }


def markdown(by_vertices: list[dict], by_frames: list[dict], summary: dict) -> str:
    head = ("| vertices | frames | bpvf | encode s | encode M vf/s | encode peak MiB | decode s | "
            "decode M vf/s | decode peak MiB |\n|---|---|---|---|---|---|---|---|---|\n")

    def rows(table: list[dict]) -> str:
        return "".join(
            f"| {r['vertices']:,} | {r['frames']} | {r['bpvf']:.3f} | {r['encode_s']:.2f} | "
            f"{r['encode_vf_per_s'] / 1e6:.2f} | {r['encode_rss'] / 2**20:.0f} | {r['decode_s']:.2f} | "
            f"{r['decode_vf_per_s'] / 1e6:.2f} | {r['decode_rss'] / 2**20:.0f} |\n" for r in table)

    g, f = summary["vertex_growth"], summary["frame_growth"]
    budget_gib = summary["budget_bytes"] / GIB
    return (
        "# Scaling of encode and decode\n\n"
        "Written by `bench/scaling.py` (synthetic tentacle of `meshseq.demo`, 12 bits, default options; "
        "each measurement in a fresh process; peak RSS includes the interpreter, numpy and numba, "
        f"{summary['baseline_rss'] / 2**20:.0f} MiB for a trivial run).\n\n"
        f"## Growing the vertex count\n\n{head}{rows(by_vertices)}\n"
        f"## Growing the frame count\n\n{head}{rows(by_frames)}\n"
        "## Growth (log-log slopes; 1.0 is linear)\n\n"
        "| with | encode time | decode time | encode memory | decode memory |\n|---|---|---|---|---|\n"
        f"| vertices (>= 10k) | {g['encode_time']:.2f} | {g['decode_time']:.2f} | {g['encode_memory']:.2f} | "
        f"{g['decode_memory']:.2f} |\n"
        f"| frames | {f['encode_time']:.2f} | {f['decode_time']:.2f} | {f['encode_memory']:.2f} | "
        f"flat: {', '.join(map(str, f['decode_memory_MiB']))} MiB |\n\n"
        "## Capacity\n\n"
        f"Streaming decode holds the connectivity, the prediction tables and a few frames: "
        f"{summary['decode_bytes_per_vertex']:.0f} bytes per vertex, independent of the frame count, so "
        f"{budget_gib:.0f} GiB decodes sequences of up to about "
        f"{summary['max_vertices_streaming_decode'] / 1e6:.0f} M vertices (the format's limit is 2^26 = 67 M) "
        f"with any number of frames.  The encoder holds the whole sequence: its peak fits "
        f"{summary['encode_bytes_per_vertex']:.0f} bytes per vertex plus "
        f"{summary['encode_bytes_per_vertex_frame']:.0f} bytes per vertex-frame (float32 input and int64 grid "
        f"coordinates, 36, plus building the synthetic input), so {budget_gib:.0f} GiB encodes a 1 M-vertex "
        f"sequence of up to about {summary['max_frames_encode_1M_vertices']:,} frames in one call.\n"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--resolutions", type=int, nargs="+", default=DEFAULT_RESOLUTIONS,
                        help="tentacle resolutions for the vertex sweep (V is about 3 R^2)")
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help="frames in the vertex sweep")
    parser.add_argument("--frame-counts", type=int, nargs="+", default=DEFAULT_FRAME_COUNTS,
                        help="frame counts of the frame sweep")
    parser.add_argument("--frame-resolution", type=int, default=DEFAULT_FRAME_RESOLUTION,
                        help="tentacle resolution of the frame sweep")
    parser.add_argument("--budget-gib", type=float, default=24.0, help="memory budget for the capacity estimate")
    parser.add_argument("--json", metavar="OUT", help="write every row and the summary as JSON")
    parser.add_argument("--markdown", metavar="OUT", help="write the report as markdown")
    parser.add_argument("--child", nargs=4, metavar=("JOB", "R", "T", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        job, resolution, frames, path = args.child
        print(json.dumps(_child(job, int(resolution), int(frames), path)))
        return 0
    baseline = _run_child("baseline", 0, 0, "")["rss"]
    print(f"baseline process: {baseline / 2**20:.0f} MiB peak RSS")
    with tempfile.TemporaryDirectory(prefix="meshseq-scaling-") as workdir:
        print(f"vertex sweep ({args.frames} frames):")
        by_vertices = [measure(r, args.frames, baseline, workdir) for r in args.resolutions]
        print(f"frame sweep (resolution {args.frame_resolution}):")
        by_frames = [measure(args.frame_resolution, t, baseline, workdir) for t in args.frame_counts]
    summary = summarise(by_vertices, by_frames, baseline, int(args.budget_gib * GIB))
    report = markdown(by_vertices, by_frames, summary)
    print("\n" + report)
    if args.json:
        Path(args.json).write_text(json.dumps({"by_vertices": by_vertices, "by_frames": by_frames,
                                               "summary": summary}, indent=2) + "\n")
    if args.markdown:
        Path(args.markdown).write_text(report)
    return 0 if all(math.isfinite(r["encode_s"]) for r in by_vertices + by_frames) else 1


if __name__ == "__main__":
    sys.exit(main())
