"""Spec 1.1 temporal prediction tools: reference frames and motion extrapolation."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq_format as ms
from meshseq_conformance import make_cases, reference
from meshseq_format.decoder import StreamDecoder
from meshseq_format.errors import InvalidOptionsError
from meshseq_format.temporal import EXTRAPOLATION, REFERENCE

from .test_codec import assert_on_grid, wave_sequence

TOOLS_OFF = ms.EncodeOptions(references=1, extrapolation=False, low_rank=False, residual_coding="plain",
                             rotation=False)


def looping_sequence(period: int = 6, repeats: int = 3) -> ms.MeshSequence:
    """A waving sphere whose motion repeats every ``period`` frames."""
    clip = wave_sequence(frames=period, subdivisions=1)
    return ms.MeshSequence(np.concatenate([clip.positions] * repeats), clip.faces, fps=clip.fps)


def accelerating_sequence(frames: int = 8) -> ms.MeshSequence:
    """Vertices on straight lines at their own constant speeds: extrapolation predicts them."""
    clip = wave_sequence(frames=1, subdivisions=1)
    base = clip.positions[0].astype(np.float64)
    velocity = 0.02 * np.sin(7 * base)
    positions = base[None] + np.arange(frames)[:, None, None] * velocity[None]
    return ms.MeshSequence(positions.astype(np.float32), clip.faces, fps=clip.fps)


def bases_used(data: bytes) -> set[int]:
    decoder = StreamDecoder(data)
    return {m.base for i in range(len(decoder.segment_starts)) for m in decoder.segment_modes(i)}


def test_repeated_poses_are_coded_from_reference_frames_almost_for_free():
    seq = looping_sequence()
    data = ms.encode(seq)
    assert_on_grid(seq, ms.decode(data), data)
    assert ms.inspect(data)["version"] in ("1.1", "1.2") and REFERENCE in bases_used(data)
    one_period = ms.encode(ms.MeshSequence(seq.positions[:6], seq.faces, fps=seq.fps))
    assert len(data) < 1.3 * len(one_period) < len(ms.encode(seq, TOOLS_OFF))


def test_extrapolation_is_chosen_for_constant_velocities_and_decodes_on_the_grid():
    seq = accelerating_sequence()
    data = ms.encode(seq, ms.EncodeOptions(references=1, error_prediction="none"))
    assert EXTRAPOLATION in bases_used(data)
    assert_on_grid(seq, ms.decode(data), data)
    assert len(data) < len(ms.encode(seq, ms.EncodeOptions(references=1, extrapolation=False, rotation=False,
                                                          error_prediction="none")))


@pytest.mark.parametrize("options", [ms.EncodeOptions(), ms.EncodeOptions(keyframe_interval=5, bits=9),
                                     ms.EncodeOptions(references=3, error_prediction="temporal")])
def test_tool_streams_reencode_to_the_same_choices_and_agree_with_the_reference_decoder(options):
    seq = looping_sequence(period=4, repeats=3)
    data = ms.encode(seq, options)
    out = ms.decode(data)
    again = ms.encode(out, options)
    # The grid step recomputed from the decoded frame 0 may differ in its last bits (as
    # in 1.0), so the streams are compared by what they code: grid, modes and size.
    first, second = StreamDecoder(data), StreamDecoder(again)
    assert np.array_equal(np.stack(list(first.iter_grid_frames())), np.stack(list(second.iter_grid_frames())))
    assert [first.segment_modes(i) for i in range(len(first.segment_starts))] == \
        [second.segment_modes(i) for i in range(len(second.segment_starts))]
    assert len(again) == len(data)
    ref = reference.decode(data)
    assert np.array_equal(np.array(ref["float_frames"], dtype=np.float32), out.positions)


def test_seeking_into_a_segment_gives_the_frames_of_a_full_decode():
    seq = looping_sequence(period=4, repeats=4)
    data = ms.encode(seq, ms.EncodeOptions(keyframe_interval=7))
    full = ms.decode(data).positions
    for start in (0, 3, 7, 12):
        frames = np.stack(list(ms.iter_frames(data, start)))
        assert np.array_equal(frames, full[start:])


def test_without_tools_the_stream_is_1_0_with_no_tool_chunk():
    seq = looping_sequence()
    info = ms.inspect(ms.encode(seq, TOOLS_OFF))
    assert info["version"] == "1.0" and info["references"] is None
    assert "TOOL" not in {c["type"] for c in info["chunks"]}


@pytest.mark.parametrize("bad", [{"references": 0}, {"references": 256}, {"references": 2.0},
                                 {"extrapolation": 1}])
def test_tool_options_are_validated(bad):
    with pytest.raises(InvalidOptionsError):
        ms.EncodeOptions(**bad)


def test_cli_tool_options_choose_between_1_2_1_1_and_1_0_streams(tmp_path, capsys):
    from meshseq.cli import main

    seq = looping_sequence()
    np.savez(tmp_path / "loop.npz", positions=seq.positions, faces=seq.faces)
    versions = {}
    PLAIN = ["--residual-coding", "plain"]   # section 8, so that only the prediction tools set the version
    morph = make_cases.morph_sequence(*make_cases.grid_mesh(6, 6), 30)
    np.savez(tmp_path / "morph.npz", positions=morph.positions, faces=morph.faces)
    for name, source_name, flags in (
            ("tools", "loop", PLAIN),
            ("plain", "loop", ["--references", "1", "--no-extrapolation", "--no-low-rank", "--no-rotation", *PLAIN]),
            ("low-rank", "morph", PLAIN), ("morph-no-low-rank", "morph", ["--no-low-rank", *PLAIN])):
        out = tmp_path / f"{name}.msq"
        assert main(["encode", str(tmp_path / f"{source_name}.npz"), "-o", str(out), *flags]) == 0
        versions[name] = ms.inspect(out.read_bytes())["version"]
    assert versions == {"tools": "1.1", "plain": "1.0", "low-rank": "1.2", "morph-no-low-rank": "1.1"}
    capsys.readouterr()
    assert main(["info", str(tmp_path / "tools.msq")]) == 0
    assert "reference" in capsys.readouterr().out
