"""The ``meshseq`` command line, in process (``main``) and as ``python -m meshseq``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import meshseq_converters
from meshseq.cli import main
from meshseq.demo import demo_sequence
from meshseq_format.model import MeshSequence

from .helpers import canonical_faces

ROOT = Path(__file__).resolve().parent.parent
SUBCOMMANDS = ("encode", "decode", "info", "eval", "demo")


def small_sequence(frames: int = 6) -> MeshSequence:
    """A 6 x 5 grid (30 vertices, 40 triangles) waving over time, its vertices in a
    scrambled order so that a codec that reorders them internally must undo it."""
    nx, ny = 6, 5
    gx, gy = np.meshgrid(np.linspace(0.0, 2.0, nx), np.linspace(0.0, 1.5, ny), indexing="ij")
    idx = np.arange(nx * ny).reshape(nx, ny)
    faces = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            faces += [(a, b, c), (a, c, d)]
    faces = np.array(faces)
    t = np.arange(frames)[:, None]
    base = np.stack([gx.ravel(), gy.ravel(), np.zeros(nx * ny)], -1)
    positions = np.repeat(base[None], frames, axis=0)
    positions[:, :, 2] = 0.3 * np.sin(1.7 * base[None, :, 0] + 0.4 * t) * np.cos(base[None, :, 1] + 0.2 * t)
    positions[:, :, 0] += 0.05 * t
    perm = np.random.default_rng(11).permutation(nx * ny)
    inverse = np.argsort(perm)
    return MeshSequence(positions[:, perm], inverse[faces], fps=24.0, name="grid")


def tolerance(seq: MeshSequence, step: float) -> float:
    """Half a quantisation step plus float32 rounding of the dequantised coordinate."""
    return step / 2 * (1 + 1e-9) + float(np.abs(seq.positions).max()) * 2.0 ** -23


def write_obj_dir(seq: MeshSequence, folder: Path) -> None:
    folder.mkdir()
    for t, frame in enumerate(seq.positions):
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in frame.astype(float).tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in seq.faces.tolist()]
        (folder / f"frame_{t:03d}.obj").write_text("\n".join(lines) + "\n")


def read_obj_dir(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    files = sorted(folder.glob("*.obj"))
    frames, faces = [], None
    for path in files:
        verts, tris = [], []
        for line in path.read_text().splitlines():
            parts = line.split()
            if parts and parts[0] == "v":
                verts.append([float(x) for x in parts[1:4]])
            elif parts and parts[0] == "f":
                tris.append([int(p.split("/")[0]) - 1 for p in parts[1:4]])
        frames.append(verts)
        faces = tris
    return np.array(frames), np.array(faces)


def run_module(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-m", "meshseq", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def assert_one_error_line(stderr: str) -> None:
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("meshseq: error:"), stderr


def run_json(capsys, argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture
def npz_input(tmp_path: Path) -> tuple[MeshSequence, Path]:
    seq = small_sequence()
    path = tmp_path / "grid.npz"
    meshseq_converters.save(seq, str(path))
    return seq, path


@pytest.fixture
def msq_file(tmp_path: Path, npz_input, capsys) -> Path:
    _, path = npz_input
    out = tmp_path / "grid.msq"
    assert main(["encode", str(path), "-o", str(out), "--bits", "10"]) == 0
    capsys.readouterr()
    return out


# ---------------------------------------------------------------- demo and help

def test_demo_sequence_is_a_plausible_open_mesh():
    seq = demo_sequence(frames=5, resolution=12)
    again = demo_sequence(frames=5, resolution=12)
    assert np.array_equal(seq.positions, again.positions) and np.array_equal(seq.faces, again.faces)
    directed = np.concatenate([seq.faces[:, [0, 1]], seq.faces[:, [1, 2]], seq.faces[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)       # consistently oriented, manifold
    undirected, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert (counts == 1).sum() == 12                                # one open boundary loop: the base
    assert not np.allclose(seq.positions[0], seq.positions[-1])     # it moves
    default = demo_sequence(frames=1)
    assert 5_000 <= default.n_vertices <= 10_000


def test_demo_in_process(capsys):
    assert main(["demo", "--frames", "4", "--resolution", "10"]) == 0
    out = capsys.readouterr().out
    for key in ("bpvf", "snr_db", "kg_error", "max_error", "rms_error", "encode_s", "decode_s"):
        assert key in out


def test_demo_default_as_module(tmp_path: Path):
    proc = run_module("demo", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert (r["frames"], r["vertices"], r["faces"]) == (60, 7489, 14928)
    assert r["bpvf"] == pytest.approx(8 * r["bytes"] / (r["vertices"] * r["frames"]))
    # every coordinate within half a step: each error vector within sqrt(3)/2 steps
    assert r["max_error"] <= np.sqrt(3) / 2 * r["step"] * 1.0001
    assert r["rms_error"] <= r["max_error"]
    assert r["snr_db"] == pytest.approx(10 * np.log10(
        (demo_sequence().positions.astype(np.float64) ** 2).sum(axis=2).mean() / r["rms_error"] ** 2), rel=1e-6)


@pytest.mark.parametrize("command", SUBCOMMANDS)
def test_help_documents_options(command, capsys):
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: meshseq " + command)
    if command in ("encode", "eval", "demo"):
        assert "--bits" in out and "default: 12" in out and "--error-prediction" in out


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "encode" in capsys.readouterr().out


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("meshseq ")


# ---------------------------------------------------------------- round trips

def test_npz_encode_info_decode(tmp_path: Path, npz_input, msq_file: Path, capsys):
    seq, _ = npz_input
    info = run_json(capsys, ["info", str(msq_file), "--json"])
    size = msq_file.stat().st_size
    assert info["version"] == "1.0"
    assert (info["frames"], info["vertices"], info["faces"], info["bits"]) == (6, 30, 40, 10)
    assert info["file_bytes"] == size
    assert info["bpvf"] == pytest.approx(8 * size / (30 * 6))
    frame0 = seq.positions[0].astype(np.float64)
    assert info["step"] == pytest.approx((frame0.max(0) - frame0.min(0)).max() / (2 ** 10 - 1), rel=1e-12)
    for chunk in info["chunks"]:
        assert 0 <= chunk["offset"] and chunk["offset"] + chunk["length"] <= size
    assert sum(info["modes"].values()) <= info["frames"] - 1

    assert main(["info", str(msq_file)]) == 0
    text = capsys.readouterr().out
    assert "bpvf" in text and "chunks" in text

    out = tmp_path / "decoded.npz"
    assert main(["decode", str(msq_file), "-o", str(out)]) == 0
    decoded = meshseq_converters.load(str(out))
    assert decoded.positions.shape == seq.positions.shape
    assert np.abs(decoded.positions.astype(np.float64) - seq.positions).max() <= tolerance(seq, info["step"])
    assert np.array_equal(canonical_faces(decoded.faces), canonical_faces(seq.faces))


def test_obj_directory_round_trip_keeps_vertex_and_face_order(tmp_path: Path, capsys):
    seq = small_sequence(frames=5)
    src = tmp_path / "frames"
    write_obj_dir(seq, src)
    stream = tmp_path / "frames.msq"
    assert main(["encode", str(src), "-o", str(stream), "--bits", "12", "--keep-face-order", "--fps", "25"]) == 0
    assert "bpvf" in capsys.readouterr().out
    info = run_json(capsys, ["info", str(stream), "--json"])
    assert (info["frames"], info["vertices"], info["fps"]) == (5, 30, 25.0)

    dst = tmp_path / "decoded"
    assert main(["decode", str(stream), "-o", str(dst)]) == 0
    positions, faces = read_obj_dir(dst)
    assert positions.shape == seq.positions.shape
    assert np.abs(positions - seq.positions).max() <= tolerance(seq, info["step"])
    assert np.array_equal(faces, seq.faces)


def test_eval_reports_consistent_figures(npz_input, capsys):
    seq, path = npz_input
    r = run_json(capsys, ["eval", str(path), "--bits", "8", "--error-prediction", "none", "--json"])
    assert (r["frames"], r["vertices"], r["faces"], r["bits"]) == (6, 30, 40, 8)
    assert r["bpvf"] == pytest.approx(8 * r["bytes"] / (30 * 6))
    assert r["max_error"] <= np.sqrt(3) * tolerance(seq, r["step"])
    assert r["snr_db"] == pytest.approx(20 * np.log10(np.sqrt(
        (seq.positions.astype(np.float64) ** 2).sum(axis=2).mean()) / r["rms_error"]), rel=1e-9)
    assert r["encode_s"] > 0 and r["decode_s"] > 0


def test_eval_reports_the_choices_fast_effort_stands_for(npz_input, capsys):
    _seq, path = npz_input
    r = run_json(capsys, ["eval", str(path), "--effort", "fast", "--json"])
    assert (r["effort"], r["error_prediction"], r["weights"]) == ("fast", "none", "uniform")
    r = run_json(capsys, ["eval", str(path), "--json"])
    assert (r["effort"], r["error_prediction"], r["weights"]) == ("default", "cost", "auto")


def test_encode_accepts_a_stream_as_input(tmp_path: Path, msq_file: Path, capsys):
    out = tmp_path / "again.msq"
    assert main(["encode", str(msq_file), "-o", str(out), "--bits", "8"]) == 0
    capsys.readouterr()
    assert run_json(capsys, ["info", str(out), "--json"])["bits"] == 8


# ---------------------------------------------------------------- bad input

def test_missing_input_as_module(tmp_path: Path):
    proc = run_module("encode", "missing.npz", "-o", "out.msq", cwd=tmp_path)
    assert proc.returncode == 1
    assert_one_error_line(proc.stderr)
    assert "missing.npz" in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_garbage_stream_as_module(tmp_path: Path):
    (tmp_path / "garbage.msq").write_bytes(b"this is not a mesh sequence\n" * 20)
    for args in (["info", "garbage.msq"], ["decode", "garbage.msq", "-o", "out.npz"]):
        proc = run_module(*args, cwd=tmp_path)
        assert proc.returncode == 1
        assert_one_error_line(proc.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["garbage.msq"]


def test_truncated_stream_as_module(tmp_path: Path, msq_file: Path):
    data = msq_file.read_bytes()
    bad = tmp_path / "cut.msq"
    bad.write_bytes(data[: len(data) // 2])
    before = sorted(p.name for p in tmp_path.iterdir())
    for args in (["decode", "cut.msq", "-o", "out.npz"], ["decode", "cut.msq", "-o", "objs"], ["info", "cut.msq"]):
        proc = run_module(*args, cwd=tmp_path)
        assert proc.returncode == 1, args
        assert_one_error_line(proc.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_corrupted_byte(tmp_path: Path, msq_file: Path, capsys):
    data = bytearray(msq_file.read_bytes())
    data[len(data) * 3 // 4] ^= 0x5A
    bad = tmp_path / "flipped.msq"
    bad.write_bytes(bytes(data))
    out = tmp_path / "out.npz"
    assert main(["decode", str(bad), "-o", str(out)]) == 1
    assert_one_error_line(capsys.readouterr().err)
    assert not out.exists()


@pytest.mark.parametrize("extra", [["--bits", "99"], ["--bits", "5"], ["--bits", "ten"],
                                   ["--keyframe-interval", "-3"], ["--error-prediction", "psychic"],
                                   ["--weights", "heavy"], ["--fps", "0"]])
def test_bad_options(tmp_path: Path, npz_input, extra, capsys):
    _, path = npz_input
    out = tmp_path / "out.msq"
    assert main(["encode", str(path), "-o", str(out), *extra]) == 2
    assert_one_error_line(capsys.readouterr().err)
    assert not out.exists()


def test_decode_refuses_to_overwrite_its_input(msq_file: Path, capsys):
    before = msq_file.read_bytes()
    assert main(["decode", str(msq_file), "-o", str(msq_file)]) != 0
    assert_one_error_line(capsys.readouterr().err)
    assert msq_file.read_bytes() == before


def test_wrong_input_type(tmp_path: Path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    out = tmp_path / "out.msq"
    assert main(["encode", str(text), "-o", str(out)]) == 1
    assert_one_error_line(capsys.readouterr().err)
    assert not out.exists()
    assert main(["info", str(tmp_path)]) == 1
    assert_one_error_line(capsys.readouterr().err)


def test_encoder_options_are_the_option_dataclass():
    """Every EncodeOptions field is an encoder option of the same name and default, and
    the options given reach the encoder unchanged."""
    import dataclasses

    from meshseq.cli import _options, build_parser
    from meshseq_format.options import EncodeOptions

    parser = build_parser()
    defaults = parser.parse_args(["encode", "in.obj", "-o", "out.msq"])
    assert _options(defaults) == EncodeOptions()
    for command in ("eval", "preview", "batch"):
        argv = [command, "in.obj"] + (["-o", "out.png"] if command == "preview" else [])
        argv += ["-o", "out"] if command == "batch" else []
        assert _options(parser.parse_args(argv)) == EncodeOptions()
    given = parser.parse_args(["encode", "in.obj", "-o", "out.msq", "--bits", "9", "--keyframe-interval", "5",
                               "--error-prediction", "thresholds", "--thresholds", "0.1", "0.2", "--weights",
                               "uniform", "--references", "3", "--no-extrapolation", "--keep-face-order"])
    expected = EncodeOptions(bits=9, keyframe_interval=5, error_prediction="thresholds", thresholds=(0.1, 0.2),
                             weights="uniform", references=3, extrapolation=False, keep_face_order=True)
    assert _options(given) == expected
    assert {f.name for f in dataclasses.fields(EncodeOptions)} == set(vars(given)) & set(vars(expected))
