"""Decode speed of the JavaScript decoder against the Python decoder and draco3d.

    python js/bench/decode_speed.py [--sequence PATH ...] [--bits 12] [--repeats 5]

For each sequence (default samba and CesiumMan from ../shared/data): encodes it with
``meshseq encode --bits N``, encodes the same frames as Draco meshes (DracoPy, edgebreaker,
``quantization_bits=N``, compression level 7, as bench/baselines/draco.py), then in the
same run times the best of ``--repeats`` whole-sequence decodes: meshseq_format (Python,
numba; compiled by a warm-up decode first), @meshseq/decoder in node (``decode()``, and
streaming every frame through ``openStream().frame(t, out)``), and draco3d (npm, wasm) in
the same node process decoding every frame and copying out positions and faces.  Times
are CPU seconds of the decoding process (on a shared machine wall time mostly measures
the other processes).  Prints vertex-frames per second and the ratios; the figures only
compare within one run.
Needs ``npm ci`` at the project root and the test extra (DracoPy).
"""

from __future__ import annotations

import argparse
import json
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ["../shared/data/seq/samba/samba.obj.tar.xz", "../shared/data/gltf/CesiumMan/CesiumMan.glb"]


def best_seconds(fn, repeats: int) -> float:
    """Best CPU time of this process (time.process_time), as the node side measures."""
    fastest = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        fastest = min(fastest, time.process_time() - t0)
    return fastest


def measure(source: Path, bits: int, repeats: int, work: Path) -> dict:
    import DracoPy
    import numpy as np

    import meshseq_converters
    import meshseq_format as ms

    stream_path = work / f"{source.name}.msq"
    subprocess.run([sys.executable, "-m", "meshseq", "encode", str(source), "--bits", str(bits), "-o", str(stream_path)],
                   check=True, cwd=ROOT, capture_output=True)
    seq = meshseq_converters.load(source)
    faces = seq.faces.astype(np.uint32)
    draco_path = work / f"{source.name}.drc"
    with draco_path.open("wb") as f:
        for frame in seq.positions:
            buffer = DracoPy.encode(frame, faces, quantization_bits=bits, compression_level=7)
            f.write(struct.pack("<I", len(buffer)) + buffer)
    data = stream_path.read_bytes()
    ms.decode(data)  # numba compilation
    python_seconds = best_seconds(lambda: ms.decode(data), repeats)
    node = subprocess.run(["node", str(ROOT / "js" / "bench" / "decode-speed.mjs"), str(stream_path), str(draco_path),
                           str(repeats)], check=True, cwd=ROOT, capture_output=True, text=True)
    result = json.loads(node.stdout)
    result.update(sequence=source.name, bits=bits, python_seconds=python_seconds)
    return result


def report(r: dict) -> str:
    vf = r["frames"] * r["vertices"]
    rate = {k: vf / r[f"{k}_seconds"] for k in ("meshseq_js", "meshseq_js_stream", "draco3d", "python")}
    return (f"{r['sequence']}: {r['frames']} frames x {r['vertices']} vertices, {r['bits']} bits; "
            f".msq {r['stream_bytes']:,} B, Draco frames {r['draco_bytes']:,} B\n"
            f"  vertex-frames/s: JS decode {rate['meshseq_js'] / 1e6:.2f} M, JS streaming {rate['meshseq_js_stream'] / 1e6:.2f} M, "
            f"draco3d {rate['draco3d'] / 1e6:.2f} M, Python {rate['python'] / 1e6:.2f} M\n"
            f"  JS / draco3d {rate['meshseq_js'] / rate['draco3d']:.2f}x, JS / Python {rate['meshseq_js'] / rate['python']:.2f}x")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequence", nargs="+", default=DEFAULT)
    parser.add_argument("--bits", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="meshseq-js-bench-") as tmp:
        results = [measure((ROOT / s).resolve(), args.bits, args.repeats, Path(tmp)) for s in args.sequence]
    print(json.dumps(results, indent=2) if args.json else "\n".join(map(report, results)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
