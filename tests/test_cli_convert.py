"""``meshseq convert`` and the input options of encode/eval (``--base``, ``--animation``,
``--node``, ``--space``): every interchange format in and out, a ``.glb`` among them,
compared with what the library reads directly and with the original frames."""

from __future__ import annotations

import io
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import meshseq_converters
from meshseq.cli import main

from .test_cli import small_sequence
from .test_converters_obj_npz import four_hundred_frame_archive, same_bits


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def obj_dir(tmp_path: Path) -> Path:
    meshseq_converters.save(small_sequence(), tmp_path / "frames/")
    return tmp_path / "frames"


def test_obj_to_point_caches_and_back_is_exact(tmp_path, obj_dir, capsys):
    original = small_sequence()
    for suffix in (".pc2", ".mdd"):
        code, out, err = run(capsys, "convert", obj_dir, tmp_path / f"anim{suffix}")
        assert (code, err) == (0, "") and "30 vertices, 40 faces, positions only" in out
        code, _, err = run(capsys, "convert", tmp_path / f"anim{suffix}", tmp_path / f"anim{suffix}.npz",
                           "--base", obj_dir / "frame_0000.obj")
        assert (code, err) == (0, "")
        back = meshseq_converters.load(tmp_path / f"anim{suffix}.npz")
        assert same_bits(back.positions, original.positions)
        assert np.array_equal(back.faces, original.faces)


def test_glb_input_with_fps_animation_and_node(tmp_path, shared, capsys):
    asset = shared("gltf/InterpolationTest/InterpolationTest.glb")
    code, out, _ = run(capsys, "convert", asset, tmp_path / "all.npz", "--fps", "10")
    assert code == 0 and "220 vertices, 110 faces" in out
    every = meshseq_converters.load(tmp_path / "all.npz")
    # the first animation ("Step Scale") spans 1.667 s (from the data's SOURCES.md)
    assert every.n_frames == math.floor(every.frame_times()[-1] * 10 + 1e-9) + 1 == 17
    assert same_bits(every.positions, meshseq_converters.load(asset, fps=10).positions)
    code, out, _ = run(capsys, "convert", asset, tmp_path / "one.npz", "--animation", "Linear Translation",
                       "--node", "Cube.006", "--space", "local")
    assert code == 0 and "24 vertices, 12 faces" in out
    one = meshseq_converters.load(tmp_path / "one.npz")
    direct = meshseq_converters.load(asset, animation="Linear Translation", node="Cube.006", space="local")
    assert same_bits(one.positions, direct.positions)
    by_index = meshseq_converters.load(asset, animation=8, node="Cube.006", space="local")
    assert same_bits(one.positions, by_index.positions)


def test_encode_glb_decode_to_every_writable_format(tmp_path, shared, capsys):
    asset = shared("gltf/BoxAnimated/BoxAnimated.glb")
    code, out, err = run(capsys, "encode", asset, "-o", tmp_path / "box.msq", "--bits", "14")
    assert (code, err) == (0, "") and "320 vertices" in out
    seq = meshseq_converters.load(asset)
    step = float(np.ptp(seq.positions[0], axis=0).max()) / (2**14 - 1)
    for output in ("box.npz", "box.pc2", "box.mdd", "objs/"):
        code, _, err = run(capsys, "decode", tmp_path / "box.msq", "-o", tmp_path / output)
        assert (code, err) == (0, ""), output
        back = meshseq_converters.load(tmp_path / output, fps=seq.fps,
                               **({"base": asset} if output.endswith(("pc2", "mdd")) else {}))
        assert back.n_frames == seq.n_frames == 112
        assert np.abs(back.positions - seq.positions).max() <= 0.5 * step * (1 + 1e-6), output


def test_eval_accepts_a_point_cache_with_its_base(tmp_path, obj_dir, capsys):
    meshseq_converters.save(small_sequence(), tmp_path / "anim.pc2")
    code, out, _ = run(capsys, "eval", tmp_path / "anim.pc2", "--base", obj_dir / "frame_0000.obj", "--json")
    assert code == 0 and '"vertices": 30' in out and '"frames": 6' in out


@pytest.mark.parametrize("argv, status, words", [
    (("convert", "{pc2}", "{tmp}/x.npz"), 2, "anim.pc2: a point cache has no faces"),
    (("convert", "{pc2}", "{tmp}/x.npz", "--base", "{tri}"), 1,
     "anim.pc2: the cache has 30 points but the base mesh {tri} has 3 vertices"),
    (("convert", "{objs}", "{tmp}/x.npz", "--animation", "1"), 2, "option(s) animation do not apply to obj input"),
    (("convert", "{objs}", "{tmp}/x.npz", "--base", "{tri}"), 2, "option(s) base do not apply to obj input"),
    (("convert", "{objs}", "{tmp}/x.xyz"), 1, "cannot write this file type"),
    (("convert", "{objs}", "{tmp}/nowhere/x.npz"), 1, "output directory does not exist"),
    (("convert", "{objs}", "{tmp}/x.npz", "--space", "galaxy"), 2, "invalid choice: 'galaxy'"),
])
def test_errors_are_one_line(tmp_path, obj_dir, capsys, argv, status, words):
    meshseq_converters.save(small_sequence(), tmp_path / "anim.pc2")
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    names = {"pc2": tmp_path / "anim.pc2", "tmp": tmp_path, "tri": tmp_path / "tri.obj", "objs": obj_dir}
    code, out, err = run(capsys, *(a.format(**names) for a in argv))
    assert code == status and out == ""
    assert err.startswith("meshseq: error: ") and err.count("\n") == 1
    assert words.format(**names) in err
    assert not (tmp_path / "x.npz").exists()


@pytest.mark.parametrize("command", ["convert", "encode", "eval"])
def test_help_documents_the_input_options(command, capsys):
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: meshseq {command}")
    for option in ("--fps", "--base", "--animation", "--node", "--space"):
        assert option in out


class _Terminal(io.StringIO):
    """Stands in for stderr on a terminal: keeps everything the progress bar draws."""

    def isatty(self) -> bool:
        return True


def test_the_reading_bar_shows_no_wrong_total_and_ends_at_the_frame_count(tmp_path, capsys, monkeypatch):
    import meshseq.cli

    archive = four_hundred_frame_archive(tmp_path / "clip.tar.xz")
    monkeypatch.setattr(meshseq.cli, "STAGE_NOTICE_S", 0.0)    # draw the bar at once
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(["convert", str(archive), str(tmp_path / "clip.npz")]) == 0
    drawn = [line for line in re.split(r"[\r\n]", terminal.getvalue()) if line.startswith("reading")]
    counts = [re.search(r"(\d+)(?:/(\d+))? *frame|(\d+)/(\d+)", line) for line in drawn]
    assert drawn and all(counts)
    totals = {m.group(4) for m in counts if m.group(4)}
    assert totals == {"400"}, drawn          # no estimate ever shown, only the real count
    assert re.search(r"\b400/400\b", drawn[-1]), drawn[-1]
