"""The format registry (``meshseq_converters.load`` / ``save``, re-exported as
``meshseq.load`` / ``save``): every format through the API, by suffix and by content,
against each format's own reader and writer."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

import meshseq
import meshseq_converters
import meshseq_format as ms
from meshseq_converters import FormatSpec, gltf, gltf_extension, npz, obj, pointcache, registry
from meshseq_format.errors import InputFormatError, InvalidOptionsError, NotAStreamError

from meshseq.demo import demo_sequence

from .test_converters_obj_npz import same_bits

OPTIONS = ms.EncodeOptions(bits=12)


@pytest.fixture
def seq():
    return demo_sequence(frames=4, resolution=6)


# name, path, the bytes that format's own writer produces (None: a directory of files)
def own_bytes(seq, name, path):
    if name == "msq":
        return ms.encode(seq, OPTIONS)
    if name == "msq.glb":
        return gltf_extension.encode(seq, OPTIONS)
    writer = {"npz": npz.save, "glb": gltf.save, "gltf": gltf.save, "pc2": pointcache.save_pc2,
              "mdd": pointcache.save_mdd}[name]
    writer(seq, path)
    return path.read_bytes()


CASES = [("npz", "a.npz"), ("glb", "a.glb"), ("gltf", "a.gltf"), ("pc2", "a.pc2"), ("mdd", "a.mdd"),
         ("msq", "a.msq"), ("msq.glb", "a.msq.glb")]


@pytest.mark.parametrize("name, filename", CASES, ids=[c[0] for c in CASES])
def test_save_writes_what_the_format_writes_and_load_reads_it_back(tmp_path, seq, name, filename):
    target = tmp_path / filename
    options = {"options": OPTIONS} if name.startswith("msq") else {}
    meshseq.save(seq, target, **options)
    written = target.read_bytes()
    assert written == own_bytes(seq, name, tmp_path / ("own-" + filename))
    extra = {"base": seq} if name in ("pc2", "mdd") else {}
    back = meshseq.load(target, **extra)
    expected = ms.decode(ms.encode(seq, OPTIONS)) if name.startswith("msq") else seq
    assert np.allclose(back.positions, expected.positions, rtol=0, atol=1e-6 if name in ("glb", "gltf") else 0)
    assert np.array_equal(back.faces, expected.faces)


def test_obj_directory_pattern_and_archive(tmp_path, seq):
    meshseq_converters.save(seq, tmp_path / "frames/")
    assert sorted(os.listdir(tmp_path / "frames")) == [f"frame_{t:04d}.obj" for t in range(4)]
    meshseq_converters.save(seq, tmp_path / "p" / "take_##.obj")
    for source in (tmp_path / "frames", str(tmp_path / "p" / "take_*.obj")):
        assert same_bits(meshseq_converters.load(source).positions, seq.positions)
    shutil.make_archive(str(tmp_path / "frames"), "gztar", tmp_path / "frames")
    archived = meshseq_converters.load(tmp_path / "frames.tar.gz")
    assert same_bits(archived.positions, seq.positions)
    assert meshseq_converters.detect(tmp_path / "frames.tar.gz").name == "obj-archive"


@pytest.mark.parametrize("name, filename", [c for c in CASES if c[0] not in ("gltf", "mdd")],
                         ids=[c[0] for c in CASES if c[0] not in ("gltf", "mdd")])
def test_content_decides_over_a_wrong_suffix(tmp_path, seq, name, filename):
    """Formats with a signature are recognised whatever the file is called."""
    own = own_bytes(seq, name, tmp_path / filename)
    disguised = tmp_path / "disguised.obj"
    disguised.write_bytes(own)
    expected = "gltf" if name == "glb" else name
    assert meshseq_converters.detect(disguised).name == expected


def test_unknown_types_and_options_are_refused(tmp_path, seq):
    (tmp_path / "x.ply").write_text("ply\n")
    with pytest.raises(InputFormatError, match="x.ply: cannot read this file type"):
        meshseq_converters.load(tmp_path / "x.ply")
    with pytest.raises(InputFormatError, match="x.xyz: cannot write this file type"):
        meshseq_converters.save(seq, tmp_path / "x.xyz")
    with pytest.raises(InputFormatError, match="no such file or directory"):
        meshseq_converters.load(tmp_path / "missing.npz")
    meshseq_converters.save(seq, tmp_path / "a.npz")
    with pytest.raises(InvalidOptionsError, match=r"option\(s\) node do not apply to npz input"):
        meshseq_converters.load(tmp_path / "a.npz", node="n")
    with pytest.raises(InvalidOptionsError, match=r"option\(s\) fallback do not apply to msq output"):
        meshseq_converters.save(seq, tmp_path / "a.msq", fallback=True)
    with pytest.raises(InvalidOptionsError, match="no format 'ply' to write"):
        meshseq_converters.save(seq, tmp_path / "a.ply", format="ply")
    (tmp_path / "bad.msq").write_bytes(b"not a stream")
    with pytest.raises(NotAStreamError, match="bad.msq: "):
        meshseq_converters.load(tmp_path / "bad.msq")


def test_a_registered_format_is_used_by_load_save_and_the_command_line(tmp_path, seq, monkeypatch):
    """What a new format module does: one register() call."""
    monkeypatch.setattr(registry, "_FORMATS", list(registry._FORMATS))
    calls = []

    def save_txt(s, path, *, progress=None, precision=6):
        calls.append(precision)
        np.savetxt(path, s.positions.reshape(-1, 3), fmt=f"%.{precision}g", header=f"{s.n_frames}")

    def load_txt(path, *, fps=None, progress=None):
        with open(path) as f:
            frames = int(f.readline().lstrip("# "))
        return ms.MeshSequence(np.loadtxt(path).reshape(frames, -1, 3), seq.faces, fps=fps or 30.0)

    meshseq_converters.register(FormatSpec("txt", (".txt",), load=load_txt, save=save_txt,
                                           sniff=lambda f: f.read(2) == b"# ", save_options=("precision",)))
    meshseq_converters.save(seq, tmp_path / "a.txt", precision=9)
    assert calls == [9]
    assert same_bits(meshseq_converters.load(tmp_path / "a.txt").positions, seq.positions)
    from meshseq.cli import main
    assert main(["convert", str(tmp_path / "a.txt"), str(tmp_path / "b.npz")]) == 0
    assert same_bits(npz.load(tmp_path / "b.npz").positions, seq.positions)


def test_every_format_is_registered():
    assert {f.name for f in meshseq_converters.formats()} >= {"npz", "obj", "obj-archive", "gltf", "pc2", "mdd",
                                                              "msq", "msq.glb"}
    assert obj.ARCHIVE_SUFFIXES == next(f for f in meshseq_converters.formats() if f.name == "obj-archive").suffixes
