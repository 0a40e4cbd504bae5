"""Untrusted input files: the hostile corpus of ``bench.hostile`` (each case run
through the command line in a child under a 1 GiB address-space limit, reading nothing
outside the asset's folder), and the resource policy (``meshseq_format.limits``) through
the API."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import tarfile
import time

import numpy as np
import pytest

import meshseq_converters as converters
import meshseq_format as ms
from bench import hostile
from meshseq.demo import demo_sequence
from meshseq_conformance import make_cases
from meshseq_format import bytesio
from meshseq_format.limits import DEFAULT_LIMITS, Limits

#: Peak RSS of a refused case: the interpreter with numpy and numba imported is ~120 MiB.
PEAK_MIB = 400
#: Wall time, a hang guard only (a shared machine can be slow); each case's CPU time is held
#: to hostile.SECONDS (python -m bench.hostile prints both).
HANG_SECONDS = 60


@pytest.mark.parametrize("case", hostile.CASES, ids=[c.name for c in hostile.CASES])
def test_hostile_case(case, tmp_path):
    result = hostile.run_case(case, tmp_path)
    assert result.problems(HANG_SECONDS) == [], (result.stdout, result.stderr)
    assert result.peak_rss_mb < PEAK_MIB


def test_the_corpus_covers_every_reader():
    assert {c.reader for c in hostile.CASES} >= {"glTF", "npz", "OBJ tar", "OBJ dir", "OBJ", "point cache", ".msq"}


# ---------------------------------------------------------------- the policy through the API

def test_limits_are_validated():
    with pytest.raises(ms.InvalidOptionsError, match="max_sequence_bytes"):
        Limits(max_sequence_bytes=0)
    assert DEFAULT_LIMITS.decode_budget(10) == 1 << 30
    assert DEFAULT_LIMITS.decode_budget(8 << 20) == 256 * (8 << 20)


@pytest.fixture(scope="module")
def stream() -> bytes:
    return ms.encode(demo_sequence(frames=12, resolution=8), ms.EncodeOptions(keyframe_interval=4))


def test_decode_refuses_beyond_its_budget_before_allocating_and_iter_frames_still_decodes(stream):
    """12 frames x 193 vertices: the frames alone are 27,792 bytes; a budget below the
    decoder's working memory plus the frames refuses decode(), pointing at iter_frames."""
    whole = ms.decode(stream)
    decoder = ms.StreamDecoder(stream)
    need = decoder.memory_needed(whole.n_frames)
    assert need - decoder.memory_needed(0) == 12 * whole.n_frames * whole.n_vertices
    tight = Limits(max_sequence_bytes=need - 1, decode_expansion=1)
    with pytest.raises(ms.LimitExceededError, match="iter_frames"):
        ms.decode(stream, tight)
    frames = list(ms.iter_frames(stream, limits=tight))
    np.testing.assert_array_equal(np.stack(frames), whole.positions)
    assert ms.decode(stream, Limits(max_sequence_bytes=need, decode_expansion=1)).n_frames == whole.n_frames


@pytest.mark.parametrize("start, stop", [(-1, None), (500, None), (3, 2)])
def test_iter_frames_out_of_range_is_a_library_error(stream, start, stop):
    with pytest.raises(ms.MeshseqError, match="outside 0..12"):
        next(ms.iter_frames(stream, start, stop))


def test_the_decoders_working_memory_estimate_bounds_what_it_allocates(stream):
    """memory_needed() is an upper bound of the traced allocation of a whole decode."""
    import tracemalloc

    ms.decode(stream)   # kernels compiled
    tracemalloc.start()
    try:
        ms.decode(stream)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= ms.StreamDecoder(stream).memory_needed(12)


def test_a_patched_vertex_count_is_refused_even_for_iter_frames():
    """Within the spec's expansion limits, but the working memory alone exceeds the budget."""
    one_segment = ms.encode(demo_sequence(frames=4, resolution=8))
    vertices = 4096 * (len(make_cases.payload_of(one_segment, b"SEGM")) + 64) // 4
    patched = make_cases.head_with_counts(one_segment, vertices=vertices)
    with pytest.raises(ms.LimitExceededError, match="more than this"):
        next(ms.iter_frames(patched, limits=Limits(max_sequence_bytes=1 << 20, decode_expansion=1)))


def test_reader_limits_can_be_raised(tmp_path):
    seq = demo_sequence(frames=3, resolution=6)
    converters.save(seq, tmp_path / "a.npz")
    small = Limits(max_sequence_bytes=12 * seq.n_vertices * seq.n_frames - 1)
    with pytest.raises(ms.LimitExceededError, match="raise Limits.max_sequence_bytes"):
        converters.load(tmp_path / "a.npz", limits=small)
    enough = dataclasses.replace(small, max_sequence_bytes=small.max_sequence_bytes + 1)
    np.testing.assert_array_equal(converters.load(tmp_path / "a.npz", limits=enough).positions, seq.positions)


def test_archive_members_are_counted(tmp_path):
    with tarfile.open(tmp_path / "a.tar", "w") as tar:
        for t in range(3):
            hostile.tar_member(tar, f"frame_{t}.obj", hostile.OBJ_FRAME)
    assert converters.load(tmp_path / "a.tar").n_frames == 3
    with pytest.raises(ms.LimitExceededError, match="more than 2 members"):
        converters.load(tmp_path / "a.tar", limits=Limits(max_members=2))


def test_a_trusted_resource_root_opts_a_wider_tree_in(tmp_path):
    """The buffer one folder up: refused by default, read with resource_root= its parent."""
    (tmp_path / "asset").mkdir()
    (tmp_path / "shared.bin").write_bytes(hostile.TRIANGLE.tobytes())
    hostile.write_json(tmp_path / "asset" / "a.gltf",
                       hostile.gltf_document([{"byteLength": 36, "uri": "../shared.bin"}]))
    with pytest.raises(ms.InputFormatError, match="resolves outside the asset's folder"):
        converters.load(tmp_path / "asset" / "a.gltf")
    seq = converters.load(tmp_path / "asset" / "a.gltf", resource_root=tmp_path)
    np.testing.assert_array_equal(seq.positions[0], hostile.TRIANGLE)
    hostile.write_json(tmp_path / "asset" / "b.gltf", hostile.gltf_document([{"byteLength": 36, "uri": "/etc/passwd"}]))
    with pytest.raises(ms.InputFormatError, match="not a relative reference"):
        converters.load(tmp_path / "asset" / "b.gltf", resource_root="/")


def test_an_external_buffer_is_read_only_up_to_its_byte_length(tmp_path):
    """A buffer file longer than byteLength (here followed by 64 MiB) is read only that far."""
    with open(tmp_path / "buffer.bin", "wb") as f:
        f.write(hostile.TRIANGLE.tobytes())
        f.truncate(64 << 20)
    hostile.write_json(tmp_path / "a.gltf", hostile.gltf_document([{"byteLength": 36, "uri": "buffer.bin"}]))
    import tracemalloc
    tracemalloc.start()
    try:
        seq = converters.load(tmp_path / "a.gltf")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_array_equal(seq.positions[0], hostile.TRIANGLE)
    assert peak < 8 << 20


def test_a_node_chain_deeper_than_the_recursion_limit(tmp_path):
    depth = 5000
    doc = hostile.gltf_document([{"byteLength": 36, "uri": hostile.data_uri(hostile.TRIANGLE.tobytes())}])
    doc["nodes"] = [{"children": [i + 1], "translation": [0, 0, 1]} for i in range(depth - 1)]
    doc["nodes"].append({"mesh": 0, "translation": [0, 0, 1]})
    (tmp_path / "a.gltf").write_text(json.dumps(doc))
    seq = converters.load(tmp_path / "a.gltf")
    np.testing.assert_allclose(seq.positions[0], hostile.TRIANGLE + [0, 0, depth])


# ---------------------------------------------------------------- signals and outputs

@pytest.fixture(scope="module")
def obj_decode(tmp_path_factory):
    """A stream whose OBJ directory decode writes for about a second, and its command."""
    folder = tmp_path_factory.mktemp("signals")
    stream = folder / "a.msq"
    stream.write_bytes(ms.encode(demo_sequence(frames=30, resolution=48)))
    return folder, [sys.executable, "-m", "meshseq", "decode", str(stream), "-o"]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_while_writing_frames_leaves_nothing(obj_decode, signum):
    """The signal arrives once the staging directory exists: one line, exit 128 + signal,
    no target directory and no staging left (as Ctrl-C always did)."""
    folder, command = obj_decode
    target = folder / f"frames-{signum}"
    proc = subprocess.Popen(command + [str(target)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not any(".meshseq-staging-" in p.name for p in folder.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.005)
    proc.send_signal(signum)
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum
    word = "interrupted" if signum == signal.SIGINT else "terminated"
    assert err.decode().splitlines()[-1] == f"meshseq: error: {word} ({signal.Signals(signum).name}); no output written"
    assert "Traceback" not in err.decode()
    assert not target.exists() and not [p for p in folder.iterdir() if ".meshseq-staging-" in p.name]


def test_stale_staging_of_a_kill_is_removed_by_the_next_run(obj_decode):
    folder, command = obj_decode
    target = folder / "frames-killed"
    proc = subprocess.Popen(command + [str(target)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not any(".meshseq-staging-" in p.name for p in folder.iterdir()):
        assert proc.poll() is None
        time.sleep(0.005)
    proc.kill()
    proc.wait()
    stale = [p for p in folder.iterdir() if ".meshseq-staging-" in p.name]
    assert stale and not target.exists()
    subprocess.run(command + [str(target)], check=True, capture_output=True, timeout=300)
    assert not [p for p in folder.iterdir() if ".meshseq-staging-" in p.name]
    assert converters.load(target).n_frames == 30


@pytest.fixture(scope="module")
def interpreter_start_up() -> float:
    """Seconds the interpreter takes to start (site packages) before any meshseq code runs:
    an interrupt in that window is Python's own (``Fatal Python error: init_import_site``)."""
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], check=True)
    return time.perf_counter() - started


@pytest.mark.parametrize("delay", [0.02, 0.1, 0.25])
def test_ctrl_c_during_start_up_is_one_line(tmp_path, interpreter_start_up, delay):
    """SIGINT while the command is still importing numpy and numba: never a traceback."""
    (tmp_path / "a.obj").write_bytes(hostile.OBJ_FRAME)
    proc = subprocess.Popen([sys.executable, "-m", "meshseq", "convert", str(tmp_path / "a.obj"),
                             str(tmp_path / "b.npz")], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(1.5 * interpreter_start_up + delay)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=120)
    assert "Traceback" not in err.decode() and len(err.decode().splitlines()) <= 2, err


def test_a_new_or_empty_obj_directory_appears_by_one_rename(tmp_path, monkeypatch):
    """No frame is ever moved into a new or empty target: the staging directory becomes it."""
    seq = demo_sequence(frames=3, resolution=6)
    moves = []
    real_replace = os.replace

    def replace(src, dst):
        moves.append(os.path.basename(dst))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    (tmp_path / "empty").mkdir()
    for target in (tmp_path / "new", tmp_path / "empty"):
        moves.clear()
        converters.save(seq, target)
        assert moves == [target.name]
        np.testing.assert_array_equal(converters.load(target).positions, seq.positions)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("x")
    converters.save(seq, tmp_path / "busy")
    assert sorted(os.listdir(tmp_path / "busy")) == ["frame_0000.obj", "frame_0001.obj", "frame_0002.obj", "notes.txt"]


# ---------------------------------------------------------------- staging, journals, recovery

_KILL_AFTER_MOVES = """
import os, signal, sys
import meshseq_converters
from meshseq.demo import demo_sequence
moves, real = [0], os.replace
def replace(src, dst):
    if os.path.basename(dst) == "journal.json":
        return real(src, dst)
    if moves[0] == int(sys.argv[2]):
        os.kill(os.getpid(), signal.SIGKILL)
    moves[0] += 1
    real(src, dst)
os.replace = replace
meshseq_converters.save(demo_sequence(frames=12, resolution=6), sys.argv[1], overwrite=True)
"""


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _populated(folder):
    """A folder with a note and 15 frames of an earlier write, and the sequence of 12 frames
    that ``_KILL_AFTER_MOVES`` writes there over them."""
    folder.mkdir()
    (folder / "notes.txt").write_text("keep")
    converters.save(demo_sequence(frames=15, resolution=6), folder / "f_####.obj")
    return demo_sequence(frames=12, resolution=6)


@pytest.mark.parametrize("moves", [0, 5, 11])
def test_a_kill_during_the_moves_into_a_populated_folder_is_completed_by_the_next_write(tmp_path, moves):
    """kill -9 after ``moves`` of the 12 frames were moved in (over the old frames 0-11;
    the old 12-14 were removed first): the reader refuses the folder, naming the journal;
    the next write into the folder, whatever it writes, rolls the moves forward."""
    folder = tmp_path / "out"
    new = _populated(folder)
    converters.save(demo_sequence(frames=2, resolution=3), tmp_path / "in.npz")
    proc = subprocess.run([sys.executable, "-c", _KILL_AFTER_MOVES, str(folder / "f_####.obj"), str(moves)],
                          capture_output=True)
    assert proc.returncode == -signal.SIGKILL
    assert len(bytesio.unfinished_writes(folder)) == 1
    with pytest.raises(ms.InputFormatError, match="stopped half-way.*meshseq-staging-.*next meshseq output"):
        converters.load(str(folder / "f_*.obj"))
    out = subprocess.run([sys.executable, "-m", "meshseq", "convert", str(folder / "f_*.obj"), str(tmp_path / "x.npz")],
                         capture_output=True, text=True)
    assert out.returncode == 1 and "stopped half-way" in out.stderr.splitlines()[-1]
    assert not (tmp_path / "x.npz").exists()
    subprocess.run([sys.executable, "-m", "meshseq", "convert", str(tmp_path / "in.npz"), str(folder / "x.npz")],
                   check=True, capture_output=True)   # any output into the folder completes the moves
    (folder / "x.npz").unlink()
    assert bytesio.unfinished_writes(folder) == []
    assert sorted(p.name for p in folder.iterdir()) == [f"f_{t:04d}.obj" for t in range(12)] + ["notes.txt"]
    np.testing.assert_array_equal(converters.load(str(folder / "f_*.obj")).positions, new.positions)
    assert (folder / "notes.txt").read_text() == "keep"


def test_a_kill_before_the_journal_leaves_the_old_frames(tmp_path):
    """Killed while staging (its journal not written): the folder is as before, and the
    next write removes the staging."""
    folder = tmp_path / "out"
    _populated(folder)
    old = converters.load(str(folder / "f_*.obj"))
    stale = folder / f".f_####.obj{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{_dead_pid()}-0123456789ab"
    stale.mkdir()
    (stale / "f_0000.obj").write_bytes(hostile.OBJ_FRAME)
    np.testing.assert_array_equal(converters.load(str(folder / "f_*.obj")).positions, old.positions)
    converters.save(demo_sequence(frames=2, resolution=3), folder / "other.npz")
    assert not stale.exists()
    np.testing.assert_array_equal(converters.load(str(folder / "f_*.obj")).positions, old.positions)


@pytest.mark.parametrize("command", [
    ["encode", "{src}", "-o", "{dir}/a.msq"],
    ["convert", "{src}", "{dir}/a.npz"],
    ["decode", "{msq}", "-o", "{dir}/a.pc2"],
    ["decode", "{msq}", "-o", "{dir}/frames/"],
    ["preview", "{src}", "-o", "{dir}/a.png"],
], ids=["encode", "convert", "decode", "decode-obj", "preview"])
def test_every_writing_command_removes_stale_staging_beside_its_target(tmp_path, command):
    """What a kill -9 of any writer leaves (a staging file or folder of a process that is
    gone) goes at the next write into that folder; a running writer's staging stays, and
    so does another machine's (the folder may be shared)."""
    src, msq, folder = tmp_path / "in.npz", tmp_path / "in.msq", tmp_path / "out"
    converters.save(demo_sequence(frames=3, resolution=6), src)
    msq.write_bytes(ms.encode(converters.load(src)))
    folder.mkdir()
    dead, alive = _dead_pid(), os.getpid()
    stale = [folder / f".a.msq{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-00000000000a.tmp",
             folder / f".b.glb{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-00000000000b.tmp",
             folder / f".frames{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-00000000000c"]
    live = [folder / f".c.npz{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{alive}-00000000000d.tmp",
            folder / f".d.npz{bytesio.STAGING_MARK}other.host-{dead}-00000000000e.tmp"]   # another machine's
    for path in stale[:2] + live:
        path.write_bytes(b"partial")
    stale[2].mkdir()
    (stale[2] / "frame_0000.obj").write_bytes(b"partial")
    argv = [a.format(src=src, msq=msq, dir=folder) for a in command]
    subprocess.run([sys.executable, "-m", "meshseq", *argv], check=True, capture_output=True, timeout=300)
    assert not any(p.exists() for p in stale) and all(p.exists() for p in live)


def test_staging_names_are_recognised_and_nothing_else(tmp_path):
    dead = _dead_pid()
    kept = ["notes.txt", f"x{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-0123456789ab.tmp",      # not hidden
            f".x{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-0123456789a.tmp",                  # 11 hex digits
            f".x{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-0123456789ab.tmp.bak", f".x.{dead}.tmp"]
    for name in kept + [f".x{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{dead}-0123456789ab.tmp"]:
        (tmp_path / name).write_bytes(b"")
    bytesio.recover_staging(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(kept)


@pytest.mark.parametrize("journal", [{"move": [], "remove": ["../victim.txt"]}, {"move": "ab", "remove": []},
                                     {"move": ["/victim.txt"], "remove": []}, [], "x"])
def test_a_journal_naming_paths_outside_its_folder_is_not_carried_out(tmp_path, journal):
    folder = tmp_path / "out"
    folder.mkdir()
    (tmp_path / "victim.txt").write_text("keep")
    staging = folder / f".f{bytesio.STAGING_MARK}{bytesio.STAGING_HOST}-{_dead_pid()}-0123456789ab"
    staging.mkdir()
    (staging / bytesio.JOURNAL).write_text(json.dumps(journal))
    bytesio.recover_staging(folder)
    assert (tmp_path / "victim.txt").read_text() == "keep" and bytesio.unfinished_writes(folder) == []
    assert not staging.exists()   # not a journal of ours: staging that nothing will finish


def test_kill_9_at_random_moments_of_a_write_into_a_populated_folder(tmp_path):
    """bench.hostile's experiment (20 kills in the report), shortened: old, complete, or a
    journal the reader refuses and the next write completes; never a mix."""
    lines = hostile.kill_experiment(tmp_path, 4, seed=3, populated=True)
    assert not [line for line in lines[1:] if "PARTIAL" in line], lines


def test_the_readers_fuzzer_finds_only_library_errors():
    """A short run of the converters' readers fuzz target, through its command line."""
    out = subprocess.run([sys.executable, "-m", "meshseq_conformance.fuzz", "--target", "readers", "--count", "300",
                          "--seed", "4", "--time-limit", "20", "--json"], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    summary = json.loads(out.stdout)
    assert sum(summary["outcomes"].values()) == 300 and summary["findings"] == []
    assert summary["outcomes"].get("decoded", 0) > 0 and summary["outcomes"].get("InputFormatError", 0) > 0


def test_the_fuzzers_peak_rss_measure():
    """--alloc-rss: an input's peak RSS growth counts the pages it touched, from a fresh
    baseline for each input (the peak is reset, freed blocks are not counted again)."""
    # In a fresh process: in a long-lived one (the test suite) the heap may already hold
    # freed, resident pages that a 32 MiB block reuses, which then add no growth.
    probe = ("import numpy as np\n"
             "from meshseq_conformance.fuzz import _PeakRss\n"
             "measure = _PeakRss()\n"
             "measure.start(); touched = np.ones(4 << 20); del touched; big = measure.growth()\n"
             "measure.start(); small = np.ones(1 << 10); print(big, measure.growth())\n")
    big, small = map(int, subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                                         check=True, timeout=120).stdout.split())
    assert big >= 30 << 20       # 32 MiB written, less what the heap had free already
    assert small < 4 << 20
    out = subprocess.run([sys.executable, "-m", "meshseq_conformance.fuzz", "--count", "30", "--seed", "5",
                          "--time-limit", "60", "--json", "--alloc-rss"], capture_output=True, text=True, timeout=900)
    summary = json.loads(out.stdout)
    assert summary["largest_allocation"]["measure"] == "peak RSS growth" and summary["findings"] == []
