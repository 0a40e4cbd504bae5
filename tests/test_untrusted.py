"""Untrusted input files: the hostile corpus of ``bench.hostile`` (each case run
through the command line in a child under a 1 GiB address-space limit, reading nothing
outside the asset's folder), and the resource policy (``meshseq_format.limits``) through
the API."""

from __future__ import annotations

import dataclasses
import json
import tarfile

import numpy as np
import pytest

import meshseq_converters as converters
import meshseq_format as ms
from bench import hostile
from meshseq.demo import demo_sequence
from meshseq_conformance import make_cases
from meshseq_format.limits import DEFAULT_LIMITS, Limits

#: Peak RSS of a refused case: the interpreter with numpy and numba imported is ~120 MiB.
PEAK_MIB = 400


@pytest.mark.parametrize("case", hostile.CASES, ids=[c.name for c in hostile.CASES])
def test_hostile_case(case, tmp_path):
    result = hostile.run_case(case, tmp_path)
    assert result.problems() == [], (result.stdout, result.stderr)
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
