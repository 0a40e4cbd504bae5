"""The ``.msq.glb`` whole-asset extension on every glTF sample: what it keeps of the
source, its size against the plain glTF and the stream alone, and the time to decode it
back to plain glTF.

    python3 -m bench.gltf_assets [--samples DIR] [--bits N] [--repeat R]

Prints one Markdown table (the README's and the extension spec's), then the decode time
of a synthetic sequence at doubling frame counts (it grows linearly: the restore writes
each primitive's targets as one bufferView and packs the buffer in one pass).  Columns:

- kept: materials / textures / images of the source that the file keeps (all of them
  unless a number is missing), the vertex attributes of the deformed primitives it
  keeps as they are (POSITION, NORMAL, indices and morph targets come from the stream;
  JOINTS/WEIGHTS/TANGENT go with the skinning), and the animations (by name).
- source: the sample's own file; plain: the plain morph-target ``.glb`` the extension
  file decodes to; ``.msq.glb``; stream: its ``.msq`` stream alone (the same bytes as
  ``meshseq encode -o x.msq`` of all the animations' frames); rest: the ``.msq.glb``
  minus the stream and the source bytes it keeps (JSON, padding, GLB headers), as a
  share of the ``.msq.glb``.
- decode: seconds to restore the plain glTF (best of ``--repeat``), and that time over
  decoding the stream alone (``meshseq_format.decode``) in the same run.

A sample none of whose animations deforms a mesh (they move nodes only, or there are
none) has nothing for the extension to carry; its row says so.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import struct
import time
from pathlib import Path

import numpy as np

import meshseq_format as ms
from meshseq_converters import gltf
from meshseq_converters import gltf_extension as gx
from meshseq_format.errors import InputFormatError
from meshseq_format.model import MeshSequence

DEFAULT_SAMPLES = "../shared/data/gltf"
_REPLACED = ("POSITION", "NORMAL", "TANGENT")


def _split(data: bytes) -> tuple[dict, int]:
    """A GLB's JSON and its JSON chunk length."""
    length, = struct.unpack_from("<I", data, 12)
    return json.loads(data[20:20 + length]), length


def _attributes(document: dict, deformed_only: bool) -> set[str]:
    out = set()
    for mesh in document.get("meshes") or []:
        for primitive in mesh["primitives"]:
            if deformed_only and gx.EXTENSION not in (primitive.get("extensions") or {}):
                continue
            out |= {a for a in primitive["attributes"]
                    if a not in _REPLACED and not a.startswith(("JOINTS_", "WEIGHTS_"))}
    return out


def _best(repeat: int, run) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = run()
        best = min(best, time.perf_counter() - start)
    return best, result


def row(path: Path, options: ms.EncodeOptions, repeat: int) -> str:
    name = path.parent.name
    source_bytes = path.stat().st_size
    try:
        data = gx.encode_asset(path, options)
    except InputFormatError as err:
        if "deform no mesh" not in str(err) and "no animations" not in str(err):
            raise
        return f"| {name} | — | no animation deforms a mesh: refused | | | {source_bytes:,} | | | | | |"
    asset = gltf.read_asset(path)
    source = asset.document
    document, json_length = _split(data)
    stream = gx.stream(data)
    info = ms.inspect(stream)
    decode_time, (plain_doc, plain_bin) = _best(repeat, lambda: gx.decode(data, name))
    stream_time, _ = _best(repeat, lambda: ms.decode(stream))
    plain = len(gltf.glb_bytes(plain_doc, plain_bin))
    ranges = document["extensions"][gx.EXTENSION]["sequences"][0]["ranges"]
    animations = document.get("animations") or []
    kept_names = [animations[r["animation"]].get("name") if "animation" in r else r.get("name") for r in ranges]
    wanted = [a.get("name") for a in source.get("animations") or []]
    counts = "/".join(f"{len(document.get(k) or [])}" + ("" if len(document.get(k) or []) == len(source.get(k) or [])
                                                         else f" of {len(source.get(k) or [])}")
                      for k in ("materials", "textures", "images"))
    deformed = _attributes(document, deformed_only=True)
    source_attrs = _attributes(source, deformed_only=False)
    attributes = ", ".join(sorted(deformed)) or "—"
    if not deformed >= source_attrs & deformed:
        attributes += " (some dropped)"
    stream_view = document["extensions"][gx.EXTENSION]["sequences"][0]["bufferView"]
    kept_source = sum(v["byteLength"] for i, v in enumerate(document.get("bufferViews") or []) if i != stream_view)
    rest = len(data) - len(stream) - kept_source
    named = f"{sum(1 for n in kept_names if n in wanted)}/{len(wanted)}"
    return (f"| {name} | {info['frames']} × {info['vertices']:,} | {counts} | {attributes} | {named} | "
            f"{source_bytes:,} | {plain:,} | {len(data):,} | {len(stream):,} | {rest:,} "
            f"({100 * rest / len(data):.1f} %, JSON {json_length:,}) | {decode_time:.3f} s "
            f"({decode_time / stream_time:.2f}×) |")


def scaling(counts: tuple[int, ...], repeat: int) -> list[str]:
    """Decode-to-glTF time of a 20 x 20 grid (400 vertices) waving over ``counts`` frames."""
    grid = np.stack(np.meshgrid(np.arange(20.0), np.arange(20.0), indexing="ij"), -1).reshape(-1, 2)
    index = np.arange(400).reshape(20, 20)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    lines = []
    for count in counts:
        t = np.arange(count)[:, None] / 30.0
        height = np.sin(grid[None, :, 0] / 3 + t) * np.cos(grid[None, :, 1] / 4 - t)
        positions = np.concatenate([np.broadcast_to(grid, (count, 400, 2)), height[..., None]], axis=2)
        data = gx.encode(MeshSequence(positions.astype(np.float32), faces, name="wave"))
        seconds, _ = _best(repeat, lambda: gx.decode(data))
        lines.append(f"{count:,} frames: {seconds:.3f} s ({1e3 * seconds / count:.3f} ms per frame)")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", default=DEFAULT_SAMPLES, help="folder of <Name>/<Name>.glb|.gltf samples")
    parser.add_argument("--bits", type=int, default=12)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    paths = sorted(Path(p) for p in glob.glob(os.path.join(args.samples, "*", "*.gl*"))
                   if p.endswith((".glb", ".gltf")))
    if not paths:
        print(f"no glTF samples in {args.samples}")
        return 1 if os.environ.get("CI", "").lower() == "true" else 0
    print(f"{gx.EXTENSION} at {args.bits} bits, 30 fps; decode best of {args.repeat}\n")
    print("| asset | frames × vertices | materials / textures / images kept | attributes kept | animations kept "
          "| source bytes | plain `.glb` | `.msq.glb` | stream | rest | decode to glTF (× stream decode) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    options = ms.EncodeOptions(bits=args.bits)
    for path in paths:
        print(row(path, options, args.repeat), flush=True)
    print("\nDecode to glTF, 400-vertex grid: " + "; ".join(scaling((250, 500, 1000, 2000), args.repeat)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
