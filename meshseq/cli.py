"""The ``meshseq`` command line: encode, decode, convert, batch, info, eval, demo, preview,
view, conformance and cache.

Every failure the library reports on purpose (``MeshseqError``), an operating-system
error, running out of memory or nesting too deep becomes one line ``meshseq: error: ...``
on stderr (control characters escaped) with exit status 1 (2 for usage errors); Ctrl-C,
SIGTERM and SIGHUP leave no partial output and exit with 128 + the signal number.  Any
other exception is a bug: one line too, its traceback with ``MESHSEQ_TRACEBACK=1``.
Warnings are one line each (``meshseq: warning: ...``).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import errno
import glob
import json
import math
import os
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from .entry import interrupted, raise_on_signals

from meshseq_format import kernels
from meshseq_format.bytesio import check_replaceable, probe_writable, write_atomically
from meshseq_format.errors import InvalidOptionsError, MeshseqError
from meshseq_format.options import DEFAULT_BITS, EFFORTS, ERROR_MODES, RESIDUAL_CODINGS, WEIGHT_MODES, EncodeOptions

if TYPE_CHECKING:       # the model needs numpy, which --help and argument errors do without
    from meshseq_format.model import MeshSequence, Progress

PROG = "meshseq"
DEFAULTS = EncodeOptions()
STREAM_FORMATS = ("msq", "msq.glb")   # registry formats that carry a .msq stream
STREAM_SUFFIXES = (".msq", ".msq.glb")  # those formats' suffixes, known before the registry is imported


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors reported as one line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        hint = f" (see '{self.prog} --help')"
        self.exit(2, f"{PROG}: error: {_one_line(message)}{hint}\n")


def _one_line(message: str) -> str:
    """``message`` on one line, control characters (from input files) escaped."""
    text = " ".join(str(message).split())
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _version() -> str:
    from meshseq_format import SPEC_VERSION, __version__
    return f"{PROG} {__version__} (format {SPEC_VERSION})"


# ---------------------------------------------------------------- progress and timing

#: A stage that lasts longer than this says so on stderr.
STAGE_NOTICE_S = 1.0


def _say(message: str) -> None:
    print(f"{PROG}: {message}", file=sys.stderr, flush=True)


def _say_compiling() -> None:
    """Once per run: numba is compiling (a kernel cache miss)."""
    if not _say_compiling.done:
        _say_compiling.done = True
        _say(f"compiling the codec kernels (first run after an install: about a minute; cached in "
             f"{kernels.cache_dir()}) ...")


_say_compiling.done = False


@contextmanager
def _stage(desc: str) -> Iterator[None]:
    """Says "DESC ..." on stderr if the stage lasts more than ``STAGE_NOTICE_S``."""
    timer = threading.Timer(STAGE_NOTICE_S, _say, (f"{desc} ...",))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


@contextmanager
def _progress(desc: str, unit: str) -> Iterator[Progress | None]:
    """A ``(done, total)`` callback drawing a tqdm bar on stderr, shown if the stage lasts
    more than a second; when stderr is not a terminal (a pipe, a log), None and the one
    line of ``_stage`` instead."""
    if not sys.stderr.isatty():
        with _stage(desc):
            yield None
        return
    from tqdm import tqdm

    bar: list = []

    def update(done: int, total: int | None) -> None:
        if not bar:
            bar.append(tqdm(total=total, desc=desc, unit=unit, delay=STAGE_NOTICE_S, leave=False,
                            file=sys.stderr, dynamic_ncols=True))
        if total != bar[0].total:      # None (still counting) until the count is known
            bar[0].total = total
        bar[0].update(done - bar[0].n)
        if done == total:              # the end is drawn, not only the last redraw before it
            bar[0].refresh()

    try:
        yield update
    finally:
        if bar:
            bar[0].close()


def _warm_up(options: EncodeOptions) -> None:
    """Compile (or load from cache) the codec kernels on a tiny sequence so that timings
    measure coding only."""
    import meshseq_format as msq

    from .demo import demo_sequence

    with _stage("loading the codec kernels"):
        tiny = demo_sequence(frames=4, resolution=6)
        warm = dataclasses.replace(options, keyframe_interval=min(options.keyframe_interval, 2))
        msq.decode(msq.encode(tiny, warm))


# ---------------------------------------------------------------- input and output

def _check_exists(path: str) -> None:
    if not glob.has_magic(path) and not os.path.exists(path):
        raise FileNotFoundError(errno.ENOENT, "no such file or directory", path)


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.exists(b) and os.path.samefile(a, b)
    except OSError:
        return False


def _check_stream_path(path: str) -> None:
    _check_exists(path)
    if os.path.isdir(path):
        raise IsADirectoryError(errno.EISDIR, "is a directory, not a .msq file", path)


def _stream_format(path: str):
    """The registry format of a stream input (``.msq``, or a ``.glb`` carrying one, also
    a glTF whose extension cannot be seen, to say what is wrong with it); any other input
    is read as a ``.msq`` stream, which says what is wrong with it."""
    import meshseq_converters

    _check_stream_path(path)
    spec = meshseq_converters.detect(path) if os.path.isfile(path) else None
    if spec is not None and spec.name in STREAM_FORMATS:
        return spec
    if spec is not None and spec.name == "gltf":   # a damaged .msq.glb: its reader says what is wrong
        return next(f for f in meshseq_converters.formats() if f.name == "msq.glb")
    return meshseq_converters.msq.FORMAT


def _source_options(args: argparse.Namespace) -> dict:
    """The input options given (``meshseq_converters.load`` keywords)."""
    return {key: value for key in ("base", "animation", "node", "space", "prim")
            if (value := getattr(args, key, None)) is not None}


def _load(paths: str | list[str], fps: float | None, **options) -> MeshSequence:
    """A sequence from anything the registry reads (several files: one sequence, in the
    order given); ``options`` are its keywords."""
    import meshseq_converters

    paths = [paths] if isinstance(paths, str) else paths
    for path in paths:
        _check_exists(path)
    with _progress("reading", "frame") as progress:
        return meshseq_converters.load(paths, fps=fps, progress=progress, **options)


def _is_frames_target(output: str) -> bool:
    """Whether the registry writes ``output`` as OBJ frames (a directory or a pattern)."""
    import meshseq_converters

    try:
        return meshseq_converters.writer(output).name == "obj"
    except MeshseqError:
        return False


def _check_output(sources: list[str], output: str, force: bool) -> None:
    """The one overwrite policy: an existing output is an error unless ``--force``
    (for OBJ frames, the files in the way: the writer checks); an input is never an
    output, nor anything but a regular file.  A single file's directory must exist and
    take new files (checked before any work); OBJ frames create theirs."""
    for source in sources:
        if _same_file(source, output):
            raise InvalidOptionsError(f"output {output} is the input file; refusing to overwrite it")
    if _is_frames_target(output):
        frames_parent = os.path.dirname(os.path.abspath(output.rstrip("/" + os.sep) or output))
        if os.path.isdir(frames_parent):      # the staging directory goes there
            probe_writable(frames_parent, output)
        return
    parent = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(parent):
        raise FileNotFoundError(errno.ENOENT, "output directory does not exist", parent)
    check_replaceable(output)                 # never a device, a FIFO or a symbolic link, even with --force
    if os.path.exists(output) and not force:
        raise FileExistsError(errno.EEXIST, "exists (--force replaces it)", output)
    probe_writable(parent, output)            # before the work, naming the user's path


def _save(seq: MeshSequence, output: str, force: bool, progress: Progress | None, **options) -> None:
    """``meshseq_converters.save``, telling the OBJ writer the overwrite policy."""
    import meshseq_converters

    if _is_frames_target(output):
        options["overwrite"] = force
    meshseq_converters.save(seq, output, progress=progress, **options)


# ---------------------------------------------------------------- options

def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _encode_parent() -> argparse.ArgumentParser:
    parent = _Parser(add_help=False)
    group = parent.add_argument_group("encoder options")
    group.add_argument("--bits", type=int, default=DEFAULTS.bits, metavar="N",
                       help=f"quantisation bits spanning frame 0's largest extent, 6..16 (default: {DEFAULT_BITS} "
                            "unless --max-error is given)")
    group.add_argument("--max-error", type=float, default=DEFAULTS.max_error, metavar="E",
                       help="lossy: a tolerance in model units instead of --bits; every decoded coordinate lies "
                            "within E of the input, the encoder choosing the grid and the cheapest residuals "
                            "that keep it so")
    group.add_argument("--keyframe-interval", type=int, default=DEFAULTS.keyframe_interval, metavar="K",
                       help="an intra-coded key frame every K frames for seeking; 0 = frame 0 only "
                            "(default: %(default)s)")
    group.add_argument("--error-prediction", choices=ERROR_MODES, default=DEFAULTS.error_prediction,
                       help="how each frame's error-vector mode is chosen: cost (fewest bits), thresholds "
                            "(the paper's rule), or one fixed mode (default: %(default)s)")
    group.add_argument("--thresholds", type=float, nargs=2, default=DEFAULTS.thresholds, metavar=("T1", "T2"),
                       help="-1 <= T1 < T2 < 1 for --error-prediction thresholds (default: %(default)s)")
    group.add_argument("--weights", choices=WEIGHT_MODES, default=DEFAULTS.weights,
                       help="first-stage prediction weights (default: %(default)s)")
    group.add_argument("--keep-face-order", action="store_true",
                       help="reproduce the input's face order and first vertices exactly (costs bits; "
                            "default: canonical order, same triangles and orientation)")
    group.add_argument("--references", type=int, default=DEFAULTS.references, metavar="R",
                       help="how many frames back (1..255) a frame may be predicted from (spec 1.1 reference "
                            "frames; 1: the previous frame only; default: %(default)s)")
    group.add_argument("--no-extrapolation", dest="extrapolation", action="store_false",
                       help="never predict a frame from the linear extrapolation of the two before it "
                            "(spec 1.1); with --references 1, --no-low-rank, --no-rotation and --residual-coding plain "
                            "the stream is a 1.0 stream")
    group.add_argument("--no-low-rank", dest="low_rank", action="store_false",
                       help="never predict a frame from a low-rank base of mean and basis shapes (spec 1.2; "
                            "offered when a few shapes describe the sequence, kept only when smaller)")
    group.add_argument("--residual-coding", choices=RESIDUAL_CODINGS, default=DEFAULTS.residual_coding,
                       help="entropy coding of the residuals: plain (spec section 8, as in 1.0), adaptive "
                            "(two-rate probabilities and per-vertex history contexts, spec 1.2 section 16), "
                            "auto: adaptive when smaller (default: %(default)s)")
    group.add_argument("--no-rotation", dest="rotation", action="store_false",
                       help="never predict a frame's vertices with the rotation-aware first stage (spec 1.2)")
    group.add_argument("--effort", choices=EFFORTS, default=DEFAULTS.effort,
                       help="default: try every tool and keep what codes smallest; fast: one pass without the "
                            "1.1/1.2 tools, error-vector prediction or trials, several times faster to encode "
                            "(default: %(default)s)")
    return parent


def _output_parent() -> argparse.ArgumentParser:
    parent = _Parser(add_help=False)
    group = parent.add_argument_group("output options")
    group.add_argument("--force", action="store_true",
                       help="replace an existing output (OBJ frames: the frame files in the way, removing "
                            "those the sequence does not rewrite); without it an existing output is an error")
    return parent


def _animation(text: str) -> str | int:
    return int(text) if text.isdigit() else text


def _input_parent() -> argparse.ArgumentParser:
    parent = _Parser(add_help=False)
    group = parent.add_argument_group("input options")
    group.add_argument("--fps", type=_positive_float, metavar="F",
                       help="frame rate of inputs that carry none, e.g. OBJ sequences; the glTF sampling "
                            "rate; for PC2 the scene rate its frame numbers count (default: the input's "
                            "own, else 30)")
    group.add_argument("--base", metavar="MESH",
                       help="for a .pc2/.mdd point cache: the mesh it was baked from (OBJ or glTF), "
                            "which gives the faces")
    group.add_argument("--animation", type=_animation, metavar="NAME|INDEX",
                       help="glTF: the animation to sample, by name or index (default: the first)")
    group.add_argument("--node", metavar="NAME", help="glTF: read only this node's mesh (default: every mesh)")
    group.add_argument("--space", choices=("world", "local"),
                       help="glTF: world positions as a renderer shows them, or the mesh's local space "
                            "(default: world)")
    group.add_argument("--prim", metavar="PATH",
                       help="USD: read only the meshes under this prim (default: the default prim)")
    return parent


def _options(args: argparse.Namespace) -> EncodeOptions:
    """The ``EncodeOptions`` of the encoder options: one per field, of the same name
    (``tests/test_cli.py`` checks that every field has its option and default)."""
    values = {field.name: getattr(args, field.name) for field in dataclasses.fields(EncodeOptions)}
    return EncodeOptions(**dict(values, thresholds=tuple(values["thresholds"])))


# ---------------------------------------------------------------- evaluation

def _evaluate(seq: MeshSequence, options: EncodeOptions) -> tuple[dict, bytes]:
    """Encode and decode in memory; sizes, distortion and timings."""
    import meshseq_format as msq
    from meshseq_format.metrics import bpvf, kg_error, max_error, rms_error, snr_db

    _warm_up(options)
    with _progress("encoding", "frame") as progress:
        start = time.perf_counter()
        data = msq.encode(seq, options, progress)
        encode_s = time.perf_counter() - start
    with _stage("decoding"):
        start = time.perf_counter()
        decoded = msq.decode(data)
    decode_s = time.perf_counter() - start
    info = msq.inspect(data)
    used = options.effective()
    T, V, F = seq.n_frames, seq.n_vertices, seq.n_faces
    raw = 12 * V * T + 12 * F
    result = {
        "name": seq.name,
        "frames": T, "vertices": V, "faces": F,
        "bits": info["bits"],
        "step": info["step"],
        "tolerance": options.max_error,
        "effort": options.effort,
        "error_prediction": used.error_prediction,   # what the encoder applied (effort="fast" sets them)
        "weights": used.weights,
        "keyframe_interval": options.keyframe_interval,
        "bytes": len(data),
        "raw_bytes": raw,
        "ratio": raw / len(data),
        "bpvf": bpvf(len(data), V, T),
        "snr_db": snr_db(seq, decoded),
        "kg_error": kg_error(seq, decoded),
        "max_error": max_error(seq, decoded),
        "rms_error": rms_error(seq, decoded),
        "encode_s": encode_s,
        "decode_s": decode_s,
    }
    return result, data


def _json_safe(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_json(payload: dict) -> None:
    print(json.dumps({k: _json_safe(v) for k, v in payload.items()}, indent=2))


def _rate(vertex_frames: int, seconds: float) -> str:
    if seconds <= 0:
        return ""
    per_s = vertex_frames / seconds
    return f"  ({per_s / 1e6:.2f} M vertex-frames/s)" if per_s >= 1e6 else f"  ({per_s / 1e3:.0f} k vertex-frames/s)"


def _print_table(r: dict) -> None:
    vf = r["frames"] * r["vertices"]
    title = f"{r['name'] or 'sequence'}: {r['frames']:,} frames x {r['vertices']:,} vertices, {r['faces']:,} faces"
    kg = r["kg_error"]
    rows = [
        ("bits", f"{r['bits']}   (step {r['step']:.4g}; "
                 + ("" if r["tolerance"] is None else f"tolerance {r['tolerance']:.4g}; ")
                 + f"error prediction: {r['error_prediction']}, weights: {r['weights']})"),
        ("bytes", f"{r['bytes']:,}   (raw float32 {r['raw_bytes']:,} bytes: {r['ratio']:.1f}x smaller)"),
        ("bpvf", f"{r['bpvf']:.3f}   bits per vertex per frame"),
        ("snr_db", f"{r['snr_db']:.2f} dB"),
        ("kg_error", f"{kg:.4f} %" if math.isfinite(kg) else "inf"),
        ("max_error", f"{r['max_error']:.4g}"),
        ("rms_error", f"{r['rms_error']:.4g}"),
        ("encode_s", f"{r['encode_s']:.3f} s{_rate(vf, r['encode_s'])}"),
        ("decode_s", f"{r['decode_s']:.3f} s{_rate(vf, r['decode_s'])}"),
    ]
    print(title)
    for key, value in rows:
        print(f"  {key:<10} {value}")


# ---------------------------------------------------------------- commands

def _cmd_encode(args: argparse.Namespace) -> int:
    import meshseq_format as msq
    import meshseq_converters
    from meshseq_converters import gltf_extension
    from meshseq_format.metrics import bpvf

    options = _options(args)
    output = args.output.lower()
    if not output.endswith((".msq", ".glb")):
        raise InvalidOptionsError(f"{args.output}: encode writes a .msq stream, or a .msq.glb / .glb carrying "
                                  f"one under {gltf_extension.EXTENSION}")
    in_gltf = output.endswith(".glb")
    if args.gltf_fallback and not in_gltf:
        raise InvalidOptionsError("--gltf-fallback applies to a .glb output only")
    _check_output(args.input, args.output, args.force)
    source = _source_options(args)
    for path in args.input:
        _check_exists(path)
    whole_asset = (in_gltf and len(args.input) == 1 and os.path.isfile(args.input[0])
                   and meshseq_converters.detect(args.input[0]).name == "gltf")
    if whole_asset:
        scene_options = [f"--{key}" for key in ("animation", "node", "space") if key in source]
        if scene_options:
            raise InvalidOptionsError(f"{' '.join(scene_options)}: a .glb output carries every animation of the "
                                      f"whole scene, in each mesh node's own space")
        with _progress("encoding", "frame") as progress:
            data = gltf_extension.encode_asset(args.input[0], options, fps=args.fps, fallback=args.gltf_fallback,
                                               progress=progress)
        write_atomically(args.output, data)
        info = msq.inspect(gltf_extension.stream(data, args.output))
        frames, vertices, faces = info["frames"], info["vertices"], info["faces"]
    else:
        seq = _load(args.input, args.fps, **source)
        with _progress("encoding", "frame") as progress:
            if in_gltf:
                meshseq_converters.save(seq, args.output, format="msq.glb", options=options,
                                        fallback=args.gltf_fallback, progress=progress)
            else:
                meshseq_converters.save(seq, args.output, format="msq", options=options, progress=progress)
        frames, vertices, faces = seq.n_frames, seq.n_vertices, seq.n_faces
    size = os.path.getsize(args.output)
    print(f"wrote {args.output}: {size:,} bytes, {bpvf(size, vertices, frames):.3f} bpvf "
          f"({frames:,} frames x {vertices:,} vertices, {faces:,} faces, "
          + (f"{options.bits or DEFAULT_BITS} bits)" if options.max_error is None else
             f"max error {options.max_error:.4g})"))
    return 0


def _cmd_decode(args: argparse.Namespace) -> int:
    from meshseq_converters import gltf, gltf_extension

    spec = _stream_format(args.input)
    _check_output([args.input], args.output, args.force)
    if spec.name == "msq.glb" and args.output.lower().endswith((".glb", ".gltf")):
        document, binary = gltf_extension.decode(Path(args.input).read_bytes(), args.input)
        pack = gltf.glb_bytes if args.output.lower().endswith(".glb") else gltf.gltf_bytes
        write_atomically(args.output, pack(document, binary))
        print(f"wrote {args.output}: the plain glTF of {args.input}")
        return 0
    with _stage("decoding"):
        seq = spec.load(args.input)
    with _progress("writing", "frame") as progress:
        _save(seq, args.output, args.force, progress)
    print(f"wrote {args.output}: {seq.n_frames:,} frames x {seq.n_vertices:,} vertices, {seq.n_faces:,} faces")
    return 0


def _cmd_convert(args: argparse.Namespace) -> int:
    import meshseq_converters

    _check_output(args.input, args.output, args.force)
    seq = _load(args.input, args.fps, **_source_options(args))
    with _progress("writing", "frame") as progress:
        _save(seq, args.output, args.force, progress)
    note = ", positions only" if args.output.lower().endswith(meshseq_converters.POINT_CACHE_SUFFIXES) else ""
    print(f"wrote {args.output}: {seq.n_frames:,} frames x {seq.n_vertices:,} vertices, "
          f"{seq.n_faces:,} faces{note}")
    return 0


def _chunk_type(value) -> str:
    if isinstance(value, (bytes, bytearray)):
        return value.decode("ascii", "replace")
    return str(value)


def _cmd_info(args: argparse.Namespace) -> int:
    import meshseq_format as msq
    from meshseq_format.container import MAGIC
    from meshseq_format.errors import errors_named

    _check_stream_path(args.input)
    data = Path(args.input).read_bytes()
    # A .msq stream is described without the converters (and numpy), so that info starts quickly.
    compressed = not data.startswith(MAGIC) and _stream_format(args.input).name == "msq.glb"
    if compressed:
        from meshseq_converters import gltf_extension
    with errors_named(args.input):
        stream = gltf_extension.stream(data, args.input) if compressed else data
        info = msq.inspect(stream)
    if compressed:
        info["container"] = f"glTF {gltf_extension.EXTENSION}, {len(data):,} bytes in all"
    info = {**info, "chunks": [{**c, "type": _chunk_type(c["type"])} for c in info.get("chunks", [])]}
    if args.json:
        _print_json({"file": args.input, **info})
        return 0
    size = info["file_bytes"]
    interval = info["keyframe_interval"]
    rows = [
        ("file", args.input),
        ("format", f"meshseq {info['version']}"),
        ("name", info.get("name") or "-"),
        ("frames", f"{info['frames']:,} at {info['fps']:g} fps"),
        ("vertices", f"{info['vertices']:,}"),
        ("faces", f"{info['faces']:,}"),
        ("bits", f"{info['bits']}   (step {info['step']:.6g})"),
        ("keyframes", f"every {interval} frames" if interval else "frame 0 only"),
        ("segments", f"{info['segments']}"),
        ("size", f"{size:,} bytes"),
        ("bpvf", f"{info['bpvf']:.3f}"),
    ]
    if "container" in info:
        rows.append(("container", f"{info['container']} ({8 * len(data) / (info['vertices'] * info['frames']):.3f} "
                                  f"bpvf with the glTF)"))
    for key, value in rows:
        print(f"{key:<10} {value}")

    chunks = info["chunks"]
    by_type: dict[str, list[int]] = {}
    for chunk in chunks:
        by_type.setdefault(chunk["type"], []).append(chunk["length"])
    print(f"\nchunks ({len(chunks)})")
    print(f"  {'type':<6} {'count':>7} {'bytes':>12} {'share':>7}")
    for kind, lengths in by_type.items():
        print(f"  {kind:<6} {len(lengths):>7,} {sum(lengths):>12,} {100 * sum(lengths) / size:>6.1f}%")
    if args.chunks:
        print(f"\n  {'#':>6} {'type':<6} {'offset':>12} {'length':>12}")
        for i, chunk in enumerate(chunks):
            print(f"  {i:>6} {chunk['type']:<6} {chunk['offset']:>12,} {chunk['length']:>12,}")

    for title, counts in (("error-vector modes (inter frames)", info.get("modes") or {}),
                          ("bases (inter frames; spec 1.1 TOOL: "
                           f"R = {info.get('references') or 'none'})", info.get("bases") or {}),
                          ("first stages (inter frames; spec 1.2 ROTN)", info.get("first_stages") or {})):
        total = sum(counts.values())
        print(f"\n{title}")
        if not total:
            print("  (no inter frames)")
        for mode, count in counts.items():
            print(f"  {mode:<13} {count:>7,}  {100 * count / total:5.1f}%" if total else f"  {mode:<13} {count:>7,}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    options = _options(args)
    seq = _load(args.input, args.fps, **_source_options(args))
    result, _ = _evaluate(seq, options)
    if args.json:
        _print_json({"input": args.input[0] if len(args.input) == 1 else args.input, **result})
    else:
        _print_table(result)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .demo import demo_sequence

    options = _options(args)
    if args.output:
        if not args.output.lower().endswith(".msq"):
            raise InvalidOptionsError(f"demo writes a .msq stream, not {args.output}")
        _check_output([], args.output, args.force)
    seq = demo_sequence(frames=args.frames, resolution=args.resolution)
    result, data = _evaluate(seq, options)
    if args.output:
        write_atomically(args.output, data)
    if args.json:
        _print_json(result)
        return 0
    _print_table(result)
    if args.output:
        print(f"\nwrote {args.output}; try: {PROG} info {args.output}")
    return 0


def _size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    try:
        size = int(width), int(height)
    except ValueError:
        size = (0, 0)
    if not sep or min(size) < 1:
        raise argparse.ArgumentTypeError(f"must be WIDTHxHEIGHT in pixels, e.g. 800x600, got {text!r}")
    return size


def _cmd_preview(args: argparse.Namespace) -> int:
    import numpy as np

    import meshseq_converters
    import meshseq_format as msq

    from . import preview

    suffix = os.path.splitext(args.output)[1].lower()
    if suffix not in (".png", ".gif"):
        raise InvalidOptionsError(f"preview writes .png or .gif, not {args.output!r}")
    preview.check_available()
    width, height = args.size
    options = preview.PreviewOptions(width=width, height=height, azimuth=args.azimuth,
                                     elevation=args.elevation, fps=args.gif_fps, error_scale=args.error_scale)
    if args.original and not args.error:
        raise InvalidOptionsError("--original only makes sense with --error")
    _check_output(args.input, args.output, args.force)
    seq = _load(args.input, args.fps, **_source_options(args))
    errors = None
    if args.error:
        if len(args.input) == 1 and meshseq_converters.detect(args.input[0]).name in STREAM_FORMATS:
            if not args.original:
                raise InvalidOptionsError("--error on a .msq input needs the sequence it was coded from: "
                                          "--original PATH")
            reference, decoded = _load(args.original, None), seq
            if reference.positions.shape != decoded.positions.shape:
                raise InvalidOptionsError(f"{args.original} has {reference.n_frames} frames x "
                                          f"{reference.n_vertices} vertices, {args.input} "
                                          f"{decoded.n_frames} x {decoded.n_vertices}")
        else:
            reference = seq
            with _progress("encoding", "frame") as progress:
                decoded = msq.decode(msq.encode(seq, _options(args), progress))
        errors = preview.vertex_errors(reference.positions, decoded.positions)
        seq = decoded
    frames = (preview.parse_frames(args.frames, seq.n_frames) if args.frames
              else preview.default_frames(seq.n_frames, animated=suffix == ".gif"))
    render = preview.render_gif if suffix == ".gif" else preview.render_png
    with _progress("drawing", "frame") as progress:
        image = render(seq.positions, np.asarray(seq.faces), frames, options, errors, progress)
    write_atomically(args.output, image)
    shown = f"frame {frames[0]}" if len(frames) == 1 else f"{len(frames)} frames"
    scale = f", errors up to {errors[frames].max():.4g}" if errors is not None else ""
    print(f"wrote {args.output}: {shown}, {width}x{height}{scale}")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from . import viewer

    viewer.check_available()
    seq = _load(args.input, args.fps, **_source_options(args))
    viewer.play(seq, fps=args.play_fps or seq.fps, loop=not args.once)
    return 0


def _byte_amount(text: str) -> int:
    units = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
    number, unit = text.rstrip("bBiI").upper()[:-1], text.rstrip("bBiI").upper()[-1:]
    if unit.isdigit() or unit == ".":
        number, unit = number + unit, ""
    try:
        value = float(number) * units[unit]
    except (KeyError, ValueError):
        value = 0
    if not (math.isfinite(value) and value >= 1):
        raise argparse.ArgumentTypeError(f"must be an amount of memory such as 8G, 512M or 1000000, got {text!r}")
    return int(value)


def _cmd_batch(args: argparse.Namespace) -> int:
    from . import batch

    if args.base is not None:
        raise InvalidOptionsError("--base does not apply to a batch: each point cache takes the mesh beside it "
                                  "with the same stem, or \"base\" in a manifest")
    cluster = args.scheduler is not None or args.dask_local is not None
    if cluster and (args.jobs is not None or args.memory is not None):
        raise InvalidOptionsError("--jobs and --memory size the local process pool; Dask workers are sized "
                                  "when they start")
    options = batch.ConvertOptions(encode=_options(args), format=args.format, gltf_fallback=args.gltf_fallback,
                                   fps=args.fps, inputs=_source_options(args))
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(batch.dask_client(args.scheduler, args.dask_local)) if cluster else None
        progress = stack.enter_context(contextlib.closing(
            batch.ProgressBar() if sys.stderr.isatty() else batch.ProgressLines(sys.stderr)))
        records = batch.batch(args.sources, args.output, options, client, jobs=args.jobs, memory=args.memory,
                              progress=progress)
    totals = batch.summary(records, time.perf_counter() - start)
    if args.json:
        print(json.dumps({"summary": totals, "records": records}, indent=2))
    else:
        print(batch.table(records))
        print(batch.summary_line(totals))
    return 1 if totals["failed"] else 0


def _cmd_conformance(args: argparse.Namespace) -> int:
    from meshseq_conformance.runner import run

    try:
        return run(args)
    except ValueError as exc:
        raise InvalidOptionsError(str(exc)) from None


def _cmd_cache(args: argparse.Namespace) -> int:
    root = kernels.cache_root()
    if args.clear:
        print(f"removed {root} ({kernels.clear_cache():,} bytes)")
    else:
        folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        print(f"{root}: {len(folders)} folder(s)" + "".join(
            f"\n  {p.name:<24} {sum(f.stat().st_size for f in p.rglob('*') if f.is_file()):>12,} bytes"
            f"{'  (this version)' if p == kernels.cache_dir() else ''}" for p in folders))
    if os.environ.get("NUMBA_CACHE_DIR"):
        print(f"NUMBA_CACHE_DIR is set: this environment caches kernels in {os.environ['NUMBA_CACHE_DIR']}, "
              f"which {PROG} leaves alone")
    return 0


# ---------------------------------------------------------------- parser and entry point

def _codes_streams(args: argparse.Namespace) -> bool:
    """Whether a command's inputs or output name a stream (.msq, .msq.glb): its coding
    kernels run (a plain .glb carrying a stream is found only when it is read)."""
    names = [*args.input, getattr(args, "output", None) or ""]
    return any(str(name).lower().endswith(STREAM_SUFFIXES) for name in names)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``meshseq`` command."""
    parser = _Parser(prog=PROG, description="Compress animated triangle meshes (fixed connectivity, "
                                            "moving vertices) into the versioned .msq format.",
                     epilog=f"Start with '{PROG} demo'.  '{PROG} COMMAND --help' documents each command.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    encode_opts, input_opts, output_opts = _encode_parent(), _input_parent(), _output_parent()
    inputs = ("INPUT: .npz, a directory / glob / .tar(.xz) of .obj frames, several .obj files (one frame "
              "each, in the order given: an unquoted frames/*.obj works), .gltf/.glb, a .pc2/.mdd point cache "
              "(with --base), or a .msq stream")
    outputs = ("OUTPUT's type follows its name: .npz, .glb/.gltf, .pc2/.mdd (positions only), or OBJ frames "
               "(a directory, or a pattern such as 'out/frame_####.obj', whose directory is created); an "
               "unknown type is refused")
    several = "the sequence to {}: one input, or several .obj files (its frames, in this order)"

    p = sub.add_parser("encode", parents=[encode_opts, input_opts, output_opts],
                       help="compress a sequence into a .msq file",
                       description=f"Compress a mesh sequence into a .msq file, or into a .msq.glb / .glb "
                                   f"carrying the stream under the MSQ_mesh_sequence_compression extension "
                                   f"(from a glTF input: the whole asset, every animation).  {inputs}.")
    p.add_argument("input", nargs="+", metavar="INPUT", help=several.format("compress"))
    p.add_argument("-o", "--output", required=True, metavar="OUT.msq|OUT.msq.glb",
                   help="the file to write (atomically); its suffix decides: .msq a raw stream, .glb the extension")
    p.add_argument("--gltf-fallback", action="store_true",
                   help="with a .glb output: also write the plain morph targets and weights animation, for "
                        "loaders without the extension (then used, not required)")
    p.set_defaults(run=_cmd_encode, kernels=True)

    p = sub.add_parser("decode", parents=[output_opts], help="expand a .msq file to an interchange format",
                       description=f"Decode a .msq file, or a .glb using the MSQ_mesh_sequence_compression "
                                   f"extension (to .glb/.gltf: the plain morph-target glTF).  {outputs}.")
    p.add_argument("input", metavar="IN.msq", help="the stream (or extension .glb) to decode")
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT", help="where to write the frames (atomically)")
    p.set_defaults(run=_cmd_decode, kernels=True)

    p = sub.add_parser("convert", parents=[input_opts, output_opts],
                       help="convert between interchange formats (no coding)",
                       description=f"Read a sequence and write it in another format, without compressing.  "
                                   f"{inputs}.  {outputs}.")
    p.add_argument("input", nargs="+", metavar="INPUT", help=several.format("read"))
    p.add_argument("output", metavar="OUTPUT", help="where to write it (atomically)")
    p.set_defaults(run=_cmd_convert, kernels=_codes_streams)

    p = sub.add_parser("info", help="show a .msq file's header, chunks and coding modes",
                       description="Show a .msq file's header, chunk table (sizes by type), bpvf and the "
                                   "error-vector modes its inter frames use; for a .glb carrying a stream "
                                   "(MSQ_mesh_sequence_compression), that stream's.  Does not decode the geometry.")
    p.add_argument("input", metavar="IN.msq", help="the stream to inspect")
    p.add_argument("--json", action="store_true", help="print everything as JSON")
    p.add_argument("--chunks", action="store_true", help="also list every chunk with its offset and length")
    p.set_defaults(run=_cmd_info)

    p = sub.add_parser("eval", parents=[encode_opts, input_opts],
                       help="encode and decode in memory; print rate, distortion and speed",
                       description=f"Encode and decode a sequence in memory and report size, bpvf, SNR "
                                   f"(paper eq. 17), KG error, max/RMS error and timings.  {inputs}.")
    p.add_argument("input", nargs="+", metavar="INPUT", help=several.format("evaluate"))
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(run=_cmd_eval, kernels=True)

    p = sub.add_parser("demo", parents=[encode_opts, output_opts],
                       help="evaluate the codec on a built-in animated mesh",
                       description="Build a procedural animated mesh (a curling tentacle), encode and decode "
                                   "it, and print the same report as 'eval'.")
    p.add_argument("--frames", type=_positive_int, default=60, metavar="N",
                   help="number of frames (default: %(default)s)")
    p.add_argument("--resolution", type=_positive_int, default=48, metavar="R",
                   help="vertices around the tentacle; 3R rings along it (default: %(default)s, 7,489 vertices)")
    p.add_argument("-o", "--output", metavar="OUT.msq", help="also write the stream to this file")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.set_defaults(run=_cmd_demo, kernels=True)

    p = sub.add_parser("preview", parents=[encode_opts, input_opts, output_opts],
                       help="draw frames to a PNG or an animated GIF",
                       description="Render frames of any input (or a .msq stream) headless to a PNG (several "
                                   "frames: one panel each) or an animated GIF.  With --error, the input is "
                                   "coded with the encoder options and each vertex is coloured by its "
                                   "reconstruction error.  Needs matplotlib (the 'preview' extra).")
    p.add_argument("input", nargs="+", metavar="INPUT", help=several.format("draw"))
    p.add_argument("-o", "--output", required=True, metavar="OUT.png|OUT.gif", help="the picture to write")
    p.add_argument("--frames", metavar="LIST",
                   help="frames to draw: N, N,M,... or START:STOP[:STEP] (default: a still shows 4 evenly "
                        "spaced frames, a GIF every frame)")
    p.add_argument("--error", action="store_true", help="colour vertices by their error after coding")
    p.add_argument("--original", metavar="PATH", help="for --error on a .msq input: the sequence it was coded from")
    p.add_argument("--error-scale", type=_positive_float, metavar="E",
                   help="error (model units) at the top of the --error colour scale (default: the largest "
                        "error); not to be confused with the encoder's --max-error tolerance")
    p.add_argument("--size", type=_size, default=(800, 600), metavar="WxH", help="picture size (default: 800x600)")
    p.add_argument("--azimuth", type=float, default=30.0, metavar="DEG",
                   help="camera angle around the vertical (y) axis (default: %(default)s)")
    p.add_argument("--elevation", type=float, default=20.0, metavar="DEG",
                   help="camera angle above the horizontal (default: %(default)s)")
    p.add_argument("--gif-fps", type=_positive_float, default=15.0, metavar="F",
                   help="GIF playback rate (default: %(default)s)")
    p.set_defaults(run=_cmd_preview, kernels=lambda args: args.error or _codes_streams(args))

    p = sub.add_parser("view", parents=[input_opts], help="play a sequence in an interactive 3D window",
                       description="Play a sequence (any input, or a .msq stream) in an open3d window.  Needs "
                                   "the optional 'viewer' extra (pip install 'meshseq[viewer]') and a display.")
    p.add_argument("input", nargs="+", metavar="INPUT", help=several.format("play"))
    p.add_argument("--play-fps", type=_positive_float, metavar="F",
                   help="playback rate (default: the sequence's frame rate)")
    p.add_argument("--once", action="store_true", help="play once instead of looping until the window closes")
    p.set_defaults(run=_cmd_view, kernels=_codes_streams)

    p = sub.add_parser("batch", parents=[encode_opts, input_opts],
                       help="convert a library of assets into an output folder, resumably, in parallel",
                       description="Convert every asset SOURCES name into OUTDIR, mirroring their folders: glTF "
                                   "files, .npz, OBJ sequences (a folder of .obj frames or a tar archive), point "
                                   "caches with the mesh of the same stem beside them.  OUTDIR/meshseq-batch.jsonl "
                                   "records each asset; a rerun converts only what changed, failed or is missing.  "
                                   "Runs in a process pool sized to the cores and memory, or on Dask.  Exit "
                                   "status 1 if any asset failed.  Input options apply to the assets whose "
                                   "format takes them.")
    p.add_argument("sources", nargs="+", metavar="SOURCE",
                   help="a file, a folder (searched recursively), a glob pattern, or a .jsonl manifest: one "
                        "JSON object per line, {\"input\": PATH, \"base\": MESH, \"output\": REL, OPTION: VALUE...}")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="the folder to write into (created)")
    p.add_argument("--format", choices=("msq", "msq.glb"), default="msq",
                   help="write .msq streams, or .msq.glb files carrying them under the glTF extension "
                        "(default: %(default)s)")
    p.add_argument("--gltf-fallback", action="store_true",
                   help="with --format msq.glb: also keep the uncompressed morph targets")
    p.add_argument("--jobs", type=_positive_int, metavar="N",
                   help="processes converting at once (default: the usable cores; 1: in this process)")
    p.add_argument("--memory", type=_byte_amount, metavar="BYTES",
                   help="memory the assets converting at once may be expected to need, e.g. 8G (default: 80%% "
                        "of what is available); a larger asset runs alone")
    cluster = p.add_mutually_exclusive_group()
    cluster.add_argument("--scheduler", metavar="tcp://HOST:8786",
                         help="run on this Dask scheduler's workers (the 'cluster' extra; paths must be the "
                              "same on every worker)")
    cluster.add_argument("--dask-local", type=_positive_int, metavar="N",
                         help="run on a Dask LocalCluster of N one-thread worker processes")
    p.add_argument("--json", action="store_true", help="print the summary and every record as JSON")
    p.set_defaults(run=_cmd_batch, kernels=True)

    from meshseq_conformance.arguments import add_arguments

    p = sub.add_parser("conformance", help="run the conformance suite against a decoder",
                       description="Decode every conformance case (conformance/manifest.json) with the built-in "
                                   "decoder, the reference decoder or an external command, and print a pass/fail "
                                   "table; exit status 1 if any case fails.")
    add_arguments(p)
    p.set_defaults(run=_cmd_conformance)

    p = sub.add_parser("cache", help="show or clear the compiled-kernel cache",
                       description=f"The numba kernels are compiled on first use and cached per user in "
                                   f"{kernels.cache_root()}, one folder per {PROG} version (other versions' "
                                   f"folders stay, and pip uninstall leaves them).  Lists the folders and "
                                   f"their sizes.")
    p.add_argument("--clear", action="store_true", help="remove the whole cache (every version's kernels)")
    p.set_defaults(run=_cmd_cache)
    return parser


def _error(message: str) -> None:
    print(f"{PROG}: error: {_one_line(message)}", file=sys.stderr)


def _warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"{PROG}: warning: {_one_line(message)}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the ``meshseq`` command with ``argv`` (default: ``sys.argv[1:]``); the exit status."""
    import warnings

    raise_on_signals()
    warnings.showwarning = _warning
    warnings.simplefilter("ignore", RuntimeWarning)   # numpy's notes on values the readers then refuse
    try:
        return _run(argv)
    except KeyboardInterrupt as exc:
        return interrupted(exc)


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    kernels.on_compile(_say_compiling)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return exc.code if isinstance(exc.code, int) else 2
    if args.command is None:
        parser.print_help()
        return 2
    uses_kernels = getattr(args, "kernels", False)
    if (uses_kernels(args) if callable(uses_kernels) else uses_kernels) and not kernels.is_cached():
        _say_compiling()    # at once, before the command's imports: a first run says why it is slow
    try:
        return args.run(args)
    except InvalidOptionsError as exc:
        _error(str(exc))
        return 2
    except MeshseqError as exc:
        _error(str(exc))
        return 1
    except OSError as exc:
        if exc.filename and exc.strerror:
            _error(f"{exc.filename}: {exc.strerror}")
        else:
            _error(str(exc) or type(exc).__name__)
        return 1
    except MemoryError:
        _error("out of memory: the input needs more than this machine gives (the limits of untrusted input are "
               "in the README)")
        return 1
    except RecursionError:
        _error("the input is nested too deeply to process")
        return 1
    except Exception as exc:  # noqa: BLE001 - a bug, still one line
        if os.environ.get("MESHSEQ_TRACEBACK"):
            raise
        _error(f"internal error {type(exc).__name__}: {exc} (a bug; MESHSEQ_TRACEBACK=1 shows where)")
        return 1
