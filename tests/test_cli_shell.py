"""The command line as a shell uses it: several input files are one sequence in the
order given (so an unquoted ``frames/*.obj`` works), outputs by their name with an
unknown type refused, one overwrite policy (``--force``) for every output kind, and a
frame pattern whose directory does not exist yet."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import meshseq_converters
from meshseq_converters import npz, obj

from .test_cli import small_sequence
from .test_cli_convert import run
from .test_converters_obj_npz import same_bits


@pytest.fixture
def frames(tmp_path):
    seq = small_sequence()
    obj.save(seq, tmp_path / "frames/")
    return seq, sorted((tmp_path / "frames").glob("*.obj"))


def test_several_obj_inputs_are_one_sequence_in_the_order_given(tmp_path, frames, capsys):
    seq, files = frames
    assert run(capsys, "convert", *files, tmp_path / "all.npz")[0] == 0
    assert same_bits(npz.load(tmp_path / "all.npz").positions, seq.positions)
    backwards = files[::-1]
    assert run(capsys, "convert", *backwards, tmp_path / "back.npz")[0] == 0
    assert same_bits(npz.load(tmp_path / "back.npz").positions, seq.positions[::-1])
    assert run(capsys, "encode", *files, "-o", tmp_path / "all.msq")[0] == 0
    assert meshseq_converters.load(tmp_path / "all.msq").n_frames == len(files)


def test_an_unquoted_glob_through_a_real_shell(tmp_path, frames):
    seq, _files = frames
    done = subprocess.run(f"{sys.executable} -m meshseq convert frames/*.obj out.npz", shell=True, cwd=tmp_path,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert same_bits(npz.load(tmp_path / "out.npz").positions, seq.positions)


def test_several_inputs_must_all_be_obj_frames(tmp_path, frames, capsys):
    _seq, files = frames
    npz.save(small_sequence(), tmp_path / "a.npz")
    code, out, err = run(capsys, "convert", files[0], tmp_path / "a.npz", tmp_path / "x.npz")
    assert code == 1 and out == "" and "several inputs make one sequence only as obj frames" in err


@pytest.mark.parametrize("output", ["x.xyz", "x.obj.txt", "x"])
def test_encode_refuses_an_output_that_is_not_a_stream(tmp_path, frames, capsys, output):
    _seq, files = frames
    code, _out, err = run(capsys, "encode", files[0], "-o", tmp_path / output)
    assert code == 2 and "encode writes a .msq stream" in err and not (tmp_path / output).exists()


def test_convert_refuses_an_unknown_output_type(tmp_path, frames, capsys):
    code, _out, err = run(capsys, "convert", tmp_path / "frames", tmp_path / "x.xyz")
    assert code == 1 and "cannot write this file type" in err and not (tmp_path / "x.xyz").exists()


@pytest.mark.parametrize("name", ["out.npz", "out.glb", "out.pc2", "out.msq.glb", "frames/", "f/take_###.obj"])
def test_one_overwrite_policy_for_every_output_kind(tmp_path, frames, capsys, name):
    """An existing output is refused (and left as it was) without --force, replaced with it."""
    seq, _files = frames
    source = tmp_path / "src.npz"
    npz.save(seq, source)
    target = tmp_path / "out" / name
    target.parent.mkdir(parents=True, exist_ok=True)
    first = run(capsys, "convert", source, target)
    assert first[0] == 0, first[2]
    before = {p: p.read_bytes() for p in sorted((tmp_path / "out").rglob("*")) if p.is_file()}
    changed = tmp_path / "changed.npz"
    npz.save(type(seq)(seq.positions[:2] + 1, seq.faces, fps=seq.fps), changed)
    code, _out, err = run(capsys, "convert", changed, target)
    assert code == 1 and ("exists (--force replaces it)" in err or "never overwrites unless told" in err), err
    assert {p: p.read_bytes() for p in sorted((tmp_path / "out").rglob("*")) if p.is_file()} == before
    assert run(capsys, "convert", changed, target, "--force")[0] == 0
    extra = {"base": seq} if name.endswith(".pc2") else {}
    back = meshseq_converters.load(str(target).replace("###", "*") if "#" in name else target, fps=seq.fps,
                                   **extra)
    coded = name.endswith(".msq.glb")   # 12-bit grid: within half a step of the box's extent / 4095
    assert back.n_frames == 2 and np.allclose(back.positions, seq.positions[:2] + 1, atol=1e-3 if coded else 1e-5)


def test_encode_and_decode_follow_the_same_policy(tmp_path, frames, capsys):
    _seq, files = frames
    assert run(capsys, "encode", *files, "-o", tmp_path / "a.msq")[0] == 0
    code, _out, err = run(capsys, "encode", *files, "-o", tmp_path / "a.msq")
    assert code == 1 and "a.msq: exists (--force replaces it)" in err
    assert run(capsys, "encode", *files, "-o", tmp_path / "a.msq", "--force")[0] == 0
    assert run(capsys, "decode", tmp_path / "a.msq", "-o", tmp_path / "a.npz")[0] == 0
    assert run(capsys, "decode", tmp_path / "a.msq", "-o", tmp_path / "a.npz")[0] == 1
    assert run(capsys, "decode", tmp_path / "a.msq", "-o", tmp_path / "a.npz", "--force")[0] == 0


def test_a_frame_pattern_creates_its_directory(tmp_path, frames, capsys):
    seq, _files = frames
    npz.save(seq, tmp_path / "src.npz")
    code, _out, err = run(capsys, "convert", tmp_path / "src.npz", tmp_path / "new" / "deeper" / "frame_####.obj")
    assert code == 0, err
    assert same_bits(obj.load(str(tmp_path / "new" / "deeper" / "frame_*.obj")).positions, seq.positions)


def test_a_slow_stage_says_so_when_stderr_is_not_a_terminal(tmp_path, frames, capsys, monkeypatch):
    import meshseq.cli

    monkeypatch.setattr(meshseq.cli, "STAGE_NOTICE_S", 0.0)
    _seq, files = frames
    code, out, err = run(capsys, "encode", *files, "-o", tmp_path / "a.msq")
    assert code == 0 and out.startswith("wrote ")
    assert err.splitlines()[:2] == ["meshseq: reading ...", "meshseq: encoding ..."]
