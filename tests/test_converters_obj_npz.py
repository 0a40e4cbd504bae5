"""npz and OBJ-sequence converters: hand-worked files, trimesh as an independent
reader, plain ``np.load``/``tarfile`` as the truth for what is on disk, real data."""

from __future__ import annotations

import io
import tarfile
from pathlib import Path

import numpy as np
import pytest
import trimesh

import meshseq_converters
from meshseq_format.errors import InputFormatError, InvalidSequenceError
from meshseq_format.model import MeshSequence

# Six vertices; vertex 6 (5 0-based) is referenced by no face, 4 and 5 (0-based 3, 4)
# are at the same place and must not be welded.
VERTS = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 1 0\nv 9 9 9\n"
VERTS_ARRAY = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 1, 0], [9, 9, 9]], np.float32)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def frame_text(offset: float, faces: str = "f 1 2 3\nf 1 3 4\n") -> str:
    """Four vertices shifted by ``offset`` in x: the frame's identity is its x."""
    return f"v {offset} 0 0\nv {offset + 1} 0 0\nv {offset + 1} 1 0\nv {offset} 1 0\n" + faces


def random_sequence(frames: int = 3, vertices: int = 50, seed: int = 3) -> MeshSequence:
    """Finite float32 values of every magnitude, from random bit patterns (plus -0.0,
    subnormals and the extremes)."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**32, size=(frames, vertices, 3), dtype=np.uint64).astype(np.uint32)
    positions = bits.view(np.float32).copy()
    positions[~np.isfinite(positions)] = 1.5
    positions[0, :6, 0] = [-0.0, 1e-45, -1.17549435e-38, 3.4028235e38, -3.4028235e38, 0.1]
    faces = rng.integers(0, vertices, size=(40, 3))
    return MeshSequence(positions, faces, fps=12.5, name="rand")


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype == np.float32 and np.array_equal(a.view(np.uint32), b.view(np.uint32))


# ---------------------------------------------------------------- OBJ syntax

@pytest.mark.parametrize("corner", ["{}", "{}/{}", "{}/{}/{}", "{}//{}"])
def test_face_corner_syntaxes(tmp_path, corner):
    faces = "".join("f " + " ".join(corner.format(i, i, i) for i in tri) + "\n" for tri in [(1, 2, 3), (3, 4, 1)])
    seq = meshseq_converters.load(write(tmp_path / "a.obj", "# header\n" + VERTS + "vt 0 0\nvn 0 0 1\n" + faces))
    assert same_bits(seq.positions[0], VERTS_ARRAY)
    assert seq.faces.tolist() == [[0, 1, 2], [2, 3, 0]]
    assert (seq.n_frames, seq.fps, seq.name) == (1, 30.0, "a")


def test_polygons_are_fan_triangulated(tmp_path):
    text = VERTS + "f 1 2 3 4\nf 2/1/1 3/1/1 4/1/1 5/1/1 6/1/1\nf 6 5 4\n"
    seq = meshseq_converters.load(write(tmp_path / "p.obj", text))
    assert seq.faces.tolist() == [[0, 1, 2], [0, 2, 3],
                                  [1, 2, 3], [1, 3, 4], [1, 4, 5],
                                  [5, 4, 3]]


def test_negative_indices_count_back_from_the_vertices_defined_so_far(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -1//1 -2//1 -3//1\nf -4 1 -1\n"
    seq = meshseq_converters.load(write(tmp_path / "n.obj", text))
    assert seq.faces.tolist() == [[0, 1, 2], [3, 2, 1], [0, 0, 3]]


def test_vertices_keep_file_order_and_unreferenced_vertices(tmp_path):
    seq = meshseq_converters.load(write(tmp_path / "u.obj", "o thing\ns 1\n" + VERTS + "usemtl m\nf 5 4 3\n"))
    assert same_bits(seq.positions[0], VERTS_ARRAY)
    assert seq.faces.tolist() == [[4, 3, 2]]


def test_odd_but_legal_lines(tmp_path):
    text = ("#c\r\n  v 1 2 3 # trailing comment\r\nv\t4\t5\t6 1.0\r\nv 7 8 9 0.1 0.2 0.3\r\n"
            "vn 1 0 0\r\n\r\n\tf 1 2 3")   # CRLF, leading blanks, w and colours, no final newline
    seq = meshseq_converters.load(write(tmp_path / "odd.obj", text))
    assert seq.positions[0].tolist() == [[1, 2, 3], [4, 5, 6], [7, 8, 9]]
    assert seq.faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("bad, line, words", [
    ("v 1 2\n", 1, "three coordinates"),
    ("v 1 2 x\n", 1, "three coordinates"),
    ("v 1 2 3\nv 1e999 0 0\n", 2, "not finite"),
    (VERTS + "f 1 2\n", 7, "at least 3"),
    (VERTS + "f 1 2 0\n", 7, "vertex index 0"),
    (VERTS + "f 1 2 3\nf 1 2 7\n", 8, "vertex index 7"),
    (VERTS + "f 1 2 -7\n", 7, "vertex index -7"),
    (VERTS + "f 1 2 3.5\n", 7, "cannot read"),
    (VERTS + "f 1 2 a/1\n", 7, "cannot read"),
    ("vn 0 0 1\n", None, "no vertices"),
])
def test_malformed_files_name_file_and_line(tmp_path, bad, line, words):
    path = write(tmp_path / "bad.obj", bad)
    with pytest.raises(InputFormatError) as info:
        meshseq_converters.load(path)
    message = str(info.value)
    assert str(path) in message and words in message
    if line is not None:
        assert f"line {line}:" in message


# ---------------------------------------------------------------- sequences

def test_directory_natural_order(tmp_path):
    for number in (10, 2, 1, 33):
        write(tmp_path / "seq" / f"{number}.obj", frame_text(number))
    write(tmp_path / "seq" / "notes.txt", "not a frame")
    write(tmp_path / "seq" / ".hidden.obj", "garbage")
    seq = meshseq_converters.load(tmp_path / "seq", fps=24)
    assert seq.positions[:, 0, 0].tolist() == [1, 2, 10, 33]
    assert (seq.n_frames, seq.n_vertices, seq.fps, seq.name) == (4, 4, 24.0, "seq")
    assert seq.faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_glob_natural_order(tmp_path):
    for number in (2, 10, 1):
        write(tmp_path / "f" / f"frame_{number}.obj", frame_text(number))
    write(tmp_path / "f" / "other_5.obj", frame_text(5))
    seq = meshseq_converters.load(str(tmp_path / "f" / "frame_*.obj"))
    assert seq.positions[:, 0, 0].tolist() == [1, 2, 10]


def test_glob_matching_nothing_says_so(tmp_path):
    write(tmp_path / "f" / "notes.txt", "not a frame")
    with pytest.raises(InputFormatError, match="no file matches this pattern"):
        meshseq_converters.load(str(tmp_path / "g*" / "*.gltf"))
    with pytest.raises(InputFormatError, match=r"no \.obj files found"):
        meshseq_converters.load(str(tmp_path / "f" / "*.txt"))


def make_archive(path: Path, mode: str, members: list[tuple[str, str]]) -> Path:
    with tarfile.open(path, mode) as tar:
        folder = tarfile.TarInfo("shots")
        folder.type = tarfile.DIRTYPE
        tar.addfile(folder)
        for name, text in members:
            data = text.encode()
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return path


@pytest.mark.parametrize("suffix, mode", [(".tar", "w"), (".tar.xz", "w:xz"), (".tgz", "w:gz")])
def test_archives_sorted_after_stream_order_reading(tmp_path, suffix, mode):
    members = [(f"shots/frame_{n}.obj", frame_text(n, "f 1/1/1 2/1/1 3/1/1 4/1/1\n")) for n in (7, 10, 0, 2)]
    members.insert(2, ("shots/README.txt", "hello"))
    archive = make_archive(tmp_path / f"shots{suffix}", mode, members)
    calls: list[tuple[int, int]] = []
    seq = meshseq_converters.load(archive, progress=lambda done, total: calls.append((done, total)))
    assert seq.positions[:, 0, 0].tolist() == [0, 2, 7, 10]
    assert seq.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert seq.name == "shots"
    assert [done for done, _ in calls][:4] == [1, 2, 3, 4] and calls[-1] == (4, 4)


def four_hundred_frame_archive(path: Path) -> Path:
    """An xz tar of 400 OBJ frames (read in one pass: the count is known only at the end)."""
    return make_archive(path, "w:xz", [(f"clip/f_{n:03d}.obj", frame_text(n)) for n in range(400)])


def test_archive_progress_counts_frames_with_an_unknown_total_and_ends_at_the_count(tmp_path):
    calls: list[tuple[int, int | None]] = []
    seq = meshseq_converters.load(four_hundred_frame_archive(tmp_path / "clip.tar.xz"),
                                  progress=lambda done, total: calls.append((done, total)))
    assert seq.n_frames == 400
    assert [done for done, _ in calls] == [*range(1, 401), 400]
    assert {total for _, total in calls[:-1]} == {None} and calls[-1] == (400, 400)


def test_frame_with_other_vertex_count_is_named(tmp_path):
    write(tmp_path / "s" / "f1.obj", frame_text(1))
    write(tmp_path / "s" / "f2.obj", frame_text(2) + "v 0 0 0\n")
    with pytest.raises(InputFormatError, match=r"f2\.obj.*5 vertices.*f1\.obj.*has 4"):
        meshseq_converters.load(tmp_path / "s")


@pytest.mark.parametrize("faces, words", [("f 1 2 3\n", "1 triangles"), ("f 1 2 3\nf 1 4 3\n", "triangle 1 is 1 4 3")])
def test_frame_with_other_faces_is_named(tmp_path, faces, words):
    archive = make_archive(tmp_path / "a.tar.xz", "w:xz",
                           [("a/m_2.obj", frame_text(2, faces)), ("a/m_1.obj", frame_text(1))])
    with pytest.raises(InputFormatError) as info:
        meshseq_converters.load(archive)
    assert "a/m_2.obj" in str(info.value) and "a/m_1.obj" in str(info.value) and words in str(info.value)


def test_same_faces_written_differently_are_accepted(tmp_path):
    write(tmp_path / "s" / "1.obj", frame_text(1, "f 1/1/1 2/2/2 3/3/3 4/4/4\n"))
    write(tmp_path / "s" / "2.obj", frame_text(2, "f 1//7 2//8 3//9\nf -4 -2 -1\n"))
    seq = meshseq_converters.load(tmp_path / "s")
    assert seq.faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_bad_inputs(tmp_path):
    with pytest.raises(InputFormatError, match="no such file"):
        meshseq_converters.load(tmp_path / "missing.obj")
    with pytest.raises(InputFormatError, match="no file matches"):
        meshseq_converters.load(str(tmp_path / "*.obj"))
    with pytest.raises(InputFormatError, match="cannot read this file type"):
        meshseq_converters.load(write(tmp_path / "x.ply", "ply\n"))
    broken = tmp_path / "broken.tar.xz"
    broken.write_bytes(b"\xfd7zXZ\x00 this is no archive")
    with pytest.raises(InputFormatError, match="broken.tar.xz"):
        meshseq_converters.load(broken)
    with pytest.raises(InvalidSequenceError):
        meshseq_converters.load(write(tmp_path / "ok.obj", frame_text(0)), fps=0)


# ---------------------------------------------------------------- OBJ output

def test_obj_write_read_is_bit_exact_and_trimesh_agrees(tmp_path):
    seq = random_sequence()
    calls: list[tuple[int, int]] = []
    meshseq_converters.save(seq, tmp_path / "out/", progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == ["frame_0000.obj", "frame_0001.obj", "frame_0002.obj"]
    back = meshseq_converters.load(tmp_path / "out", fps=seq.fps)
    assert same_bits(back.positions, seq.positions)
    assert np.array_equal(back.faces, seq.faces)
    for t, name in enumerate(files):
        mesh = trimesh.load(tmp_path / "out" / name, process=False, maintain_order=True)
        assert np.array_equal(mesh.vertices.astype(np.float32), seq.positions[t])
        assert np.array_equal(mesh.faces, seq.faces)


def test_obj_pattern_output_names(tmp_path):
    seq = random_sequence(frames=12, vertices=6)
    meshseq_converters.save(seq, tmp_path / "o" / "take_#.obj")
    names = sorted((tmp_path / "o").iterdir(), key=lambda p: p.name)
    assert [p.name for p in names] == [f"take_{t:02d}.obj" for t in range(12)]
    assert same_bits(meshseq_converters.load(str(tmp_path / "o" / "take_*.obj")).positions, seq.positions)
    meshseq_converters.save(random_sequence(frames=1, vertices=6), tmp_path / "single.obj")
    assert meshseq_converters.load(tmp_path / "single.obj").n_frames == 1
    with pytest.raises(InputFormatError, match="pattern"):
        meshseq_converters.save(seq, tmp_path / "many.obj")


def test_obj_output_never_overwrites(tmp_path):
    seq = random_sequence(frames=2, vertices=6)
    meshseq_converters.save(seq, tmp_path / "out")
    before = {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()}
    with pytest.raises(InputFormatError, match="never overwrites"):
        meshseq_converters.save(random_sequence(frames=2, vertices=6, seed=9), tmp_path / "out")
    with pytest.raises(InputFormatError, match="never overwrites"):
        meshseq_converters.save(seq, tmp_path / "out" / "frame_##.obj")
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before


def test_failed_obj_write_leaves_nothing(tmp_path):
    def fail_at_second(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        meshseq_converters.save(random_sequence(), tmp_path / "new", progress=fail_at_second)
    write(tmp_path / "old" / "keep.txt", "x")
    with pytest.raises(KeyboardInterrupt):
        meshseq_converters.save(random_sequence(), tmp_path / "old" / "f_###.obj", progress=fail_at_second)
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == ["old", "old/keep.txt"]


# ---------------------------------------------------------------- npz

def test_npz_round_trip_keeps_every_key(tmp_path):
    seq = random_sequence()
    seq = MeshSequence(seq.positions, seq.faces, fps=25.0, times=np.array([0.0, 0.5, 2.25]), name="rand")
    path = tmp_path / "s.npz"
    meshseq_converters.save(seq, path)
    with np.load(path, allow_pickle=False) as raw:
        assert sorted(raw.files) == ["faces", "fps", "name", "positions", "times"]
        assert same_bits(raw["positions"], seq.positions)
        assert raw["faces"].dtype == np.int64 and np.array_equal(raw["faces"], seq.faces)
        assert float(raw["fps"]) == 25.0 and str(raw["name"]) == "rand"
    back = meshseq_converters.load(path)
    assert same_bits(back.positions, seq.positions) and np.array_equal(back.faces, seq.faces)
    assert (back.fps, back.name) == (25.0, "rand") and back.times.tolist() == [0.0, 0.5, 2.25]
    assert meshseq_converters.load(path, fps=10).fps == 10.0
    meshseq_converters.save(back, path)   # replaces an existing npz
    assert [p.name for p in tmp_path.iterdir()] == ["s.npz"]


def test_npz_minimal_keys_and_errors(tmp_path):
    np.savez(tmp_path / "min.npz", positions=np.zeros((2, 3, 3), np.float64), faces=np.array([[0, 1, 2]], np.int32))
    seq = meshseq_converters.load(tmp_path / "min.npz")
    assert seq.positions.dtype == np.float32 and seq.faces.dtype == np.int64
    assert (seq.n_frames, seq.fps, seq.name, seq.times) == (2, 30.0, "min", None)
    np.savez(tmp_path / "nofaces.npz", positions=np.zeros((2, 3, 3)))
    with pytest.raises(InputFormatError, match="nofaces.npz.*faces"):
        meshseq_converters.load(tmp_path / "nofaces.npz")
    np.savez(tmp_path / "badidx.npz", positions=np.zeros((1, 3, 3)), faces=np.array([[0, 1, 3]]))
    with pytest.raises(InputFormatError, match="badidx.npz"):
        meshseq_converters.load(tmp_path / "badidx.npz")
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(InputFormatError, match="junk.npz"):
        meshseq_converters.load(tmp_path / "junk.npz")


# ---------------------------------------------------------------- real data

def members(archive: Path, names: set[str], folder: Path) -> dict[str, Path]:
    """Extract the named members (one pass) with plain tarfile."""
    found = {}
    with tarfile.open(archive, "r|*") as tar:
        for member in tar:
            if member.name in names:
                found[member.name] = write(folder / Path(member.name).name, tar.extractfile(member).read().decode())
                if len(found) == len(names):
                    break
    return found


def assert_frame_matches_trimesh(positions: np.ndarray, faces: np.ndarray, path: Path) -> None:
    mesh = trimesh.load(path, process=False, maintain_order=True)
    assert np.array_equal(positions, mesh.vertices.astype(np.float32))
    assert np.array_equal(faces, mesh.faces)


def test_samba(tmp_path, shared):
    archive = shared("seq/samba/samba.obj.tar.xz")
    seq = meshseq_converters.load(archive)
    assert seq.positions.shape == (175, 9971, 3) and seq.faces.shape == (19938, 3)
    assert (seq.name, seq.fps) == ("samba", 30.0)
    files = members(archive, {"samba/mesh_0000.obj", "samba/mesh_0174.obj"}, tmp_path)
    assert_frame_matches_trimesh(seq.positions[0], seq.faces, files["samba/mesh_0000.obj"])
    assert_frame_matches_trimesh(seq.positions[174], seq.faces, files["samba/mesh_0174.obj"])


def test_lion_poses(tmp_path, shared):
    archive = shared("seq/lion-poses/lion-poses.tgz")
    seq = meshseq_converters.load(archive)
    assert seq.positions.shape == (10, 5000, 3) and seq.faces.shape == (9996, 3)
    files = members(archive, {"lion-poses/lion-01.obj", "lion-poses/lion-02.obj", "lion-poses/lion-reference.obj"},
                    tmp_path)
    assert_frame_matches_trimesh(seq.positions[0], seq.faces, files["lion-poses/lion-01.obj"])
    assert_frame_matches_trimesh(seq.positions[1], seq.faces, files["lion-poses/lion-02.obj"])
    assert_frame_matches_trimesh(seq.positions[9], seq.faces, files["lion-poses/lion-reference.obj"])
