"""The benchmark's baselines are real codecs: their decoders give back what their
encoders were given (on meshseq's grid, or within the codec's stated error), and
bench/rd.py writes rows whose figures agree with an independent recomputation."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import meshseq_format as ms
from bench import rd, tolerance
from bench.baselines import deltas, draco, elp, gltfpack, meshopt, pca
from meshseq.demo import demo_sequence
from meshseq_format.model import MeshSequence
from meshseq_format.quantize import Grid
from tests.conftest import node_package

from .helpers import canonical_faces

BITS = 10


@pytest.fixture(scope="module")
def seq() -> MeshSequence:
    return demo_sequence(frames=8, resolution=6)


def on_grid(seq: MeshSequence, bits: int = BITS) -> np.ndarray:
    grid = Grid.for_frame(seq.positions[0], bits)
    return grid.dequantize(grid.quantize(seq.positions))


def same_triangles(a: np.ndarray, b: np.ndarray) -> bool:
    """Same oriented triangles, whatever the face order and each face's first vertex."""
    return canonical_faces(a) == canonical_faces(b)


def test_elp_is_lossless_on_the_grid(seq):
    out = elp.decode(elp.encode(seq, BITS))
    assert np.array_equal(out.positions, on_grid(seq))
    assert same_triangles(out.faces, seq.faces)


def test_elp_predicts_a_translation_exactly(seq):
    """Under a translation by a whole number of grid steps every displacement is the
    same vector, and a parallelogram of a constant field is that vector: each extra
    frame's only non-zero residual is rank 0's (nothing earlier to predict from), so it
    costs a few dozen bits plus the zero flags (a wrong predictor: ~3 bits per vertex)."""
    grid = Grid.for_frame(seq.positions[0], BITS)
    q0 = grid.quantize(seq.positions[0])
    moving = np.stack([grid.dequantize(q0 + t * np.array([7, -3, 2])) for t in range(20)])
    translated = MeshSequence(moving, seq.faces)
    still = MeshSequence(moving[:1], seq.faces)
    extra_bits = 8 * (len(elp.encode(translated, BITS)) - len(elp.encode(still, BITS)))
    assert extra_bits < 19 * (32 + 0.2 * seq.n_vertices)
    assert np.array_equal(elp.decode(elp.encode(translated, BITS)).positions, on_grid(translated))


def test_pca_full_rank_is_exact_on_the_grid(seq):
    data = pca.encode(seq, pca.PcaOptions(BITS, k=seq.n_frames, precision=1 / 16))
    out = pca.decode(data)
    assert np.array_equal(out.positions, on_grid(seq))
    assert same_triangles(out.faces, seq.faces)


def test_pca_rank_one_motion_needs_one_shape(seq):
    """mean + a(t) * shape: one basis vector carries it to within a grid step (the
    grid's own rounding is not rank one; each quantisation adds <= 0.5/sqrt(12) RMS)."""
    a = np.linspace(-1, 1, 12, dtype=np.float32)[:, None, None]
    shape = seq.positions[3] - seq.positions[0]
    rank_one = MeshSequence(seq.positions[0] + a * shape, seq.faces)
    grid = Grid.for_frame(rank_one.positions[0], BITS)
    decoded = pca.decode(pca.encode(rank_one, pca.PcaOptions(BITS, k=1)))
    error_steps = np.abs(grid.quantize(decoded.positions) - grid.quantize(rank_one.positions))
    assert error_steps.max() <= 1


def test_pca_error_falls_with_k(seq):
    errors = [np.abs(pca.decode(pca.encode(seq, pca.PcaOptions(BITS, k=k))).positions - seq.positions).max()
              for k in (1, 3, seq.n_frames)]
    assert errors[0] > errors[1] > errors[2]


@pytest.mark.parametrize("name", sorted(deltas.compressors()))
def test_delta_compressors_are_lossless_on_the_grid(seq, name):
    out = deltas.decode(deltas.encode(seq, BITS, name), name)
    assert np.array_equal(out.positions, on_grid(seq))
    assert np.array_equal(out.faces, seq.faces)


@pytest.mark.parametrize("mode,zstd", [("positions", False), ("deltas", False), ("deltas", True)])
def test_meshopt_is_lossless_on_the_grid(seq, mode, zstd):
    node_package("meshoptimizer")
    out = meshopt.decode(meshopt.encode(seq, BITS, mode, zstd), zstd)
    assert np.array_equal(out.positions, on_grid(seq))
    assert same_triangles(out.faces, seq.faces)


def test_draco_errors_stay_within_its_half_step(seq):
    """Draco quantises each frame's bounding box with 2^bits - 1 steps of its largest
    extent; after matching vertices every coordinate is within half a step."""
    pytest.importorskip("DracoPy")
    frames = draco.decode(draco.encode(seq, BITS))
    decoded = draco.input_order(seq, frames, BITS)
    for t, frame in enumerate(seq.positions):
        step = float((frame.max(axis=0) - frame.min(axis=0)).max()) / (2**BITS - 1)
        assert np.abs(decoded[t] - frame).max() <= 0.5 * step * (1 + 1e-5) + 1e-6


def test_rd_rows_agree_with_a_recomputation(seq, tmp_path):
    source = tmp_path / "tiny.npz"
    np.savez(source, positions=seq.positions, faces=seq.faces)
    assert rd.main(["--sequence", str(source), "--bits", "8", "--methods", "meshseq", "elp", "pca-k2",
                    "--pca-k", "2", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "rd-tiny.json").read_text())
    rows = {r["method"]: r for r in report["rows"]}
    assert set(rows) == {"meshseq", "elp", "pca-k2"}
    with open(tmp_path / "rd-tiny.csv") as f:
        assert len(list(csv.DictReader(f))) == 3
    vf = seq.n_vertices * seq.n_frames
    step = Grid.for_frame(seq.positions[0], 8).step
    diagonal = np.linalg.norm(seq.positions.max(axis=(0, 1)) - seq.positions.min(axis=(0, 1)))
    for name in ("meshseq", "elp"):
        row = rows[name]
        assert row["lossless_on_grid"]
        assert row["bpvf"] == pytest.approx(8 * row["bytes"] / vf)
        assert row["bpvf_without_frame0"] == pytest.approx(
            8 * (row["bytes"] - row["bytes_frame0"]) / (seq.n_vertices * (seq.n_frames - 1)))
        assert row["max_error_rel"] * diagonal <= 0.5 * step * np.sqrt(3) * (1 + 1e-6)
        ref = on_grid(seq, 8).astype(np.float64)
        snr = 10 * np.log10((seq.positions.astype(np.float64) ** 2).sum() / ((seq.positions - ref) ** 2).sum())
        assert row["snr_db"] == pytest.approx(snr)
    assert rows["pca-k2"]["k"] == 2 and not rows["pca-k2"]["lossless_on_grid"]


@pytest.mark.parametrize("mode", ["", "-cc"])
def test_gltfpack_round_trip_stays_near_its_grid(seq, mode):
    """Our export, gltfpack -vp BITS, meshopt decompression and our import: every vertex
    within two steps of a BITS grid over the sequence's box (gltfpack quantises the base
    positions and the morph deltas, each to half a step of its own grid)."""
    node_package("gltfpack")
    node_package("meshoptimizer")
    data = gltfpack.encode(seq, BITS, mode)
    decoded = gltfpack.positions(seq, BITS, gltfpack.decode(data, fps=seq.fps))
    extent = float((seq.positions.max(axis=(0, 1)) - seq.positions.min(axis=(0, 1))).max())
    assert np.abs(decoded - seq.positions).max() <= 2 * extent / (2**BITS - 1)


def test_report_plots_and_tables(seq, tmp_path):
    """report.py turns rd.py's rows into the two RD plots, the ablation plot and a
    markdown table that carries the measured figures."""
    from bench import report

    source = tmp_path / "tiny.npz"
    np.savez(source, positions=seq.positions, faces=seq.faces)
    assert rd.main(["--sequence", str(source), "--bits", "8", "10", "--methods", "meshseq", "meshseq-no-evp",
                    "xz-deltas", "--memory-bits", "--out", str(tmp_path)]) == 0
    assert report.main(["--results", str(tmp_path), "--headline-bits", "10"]) == 0
    for name in ("rd-tiny-snr.png", "rd-tiny-kg.png", "ablations.png"):
        png = (tmp_path / name).read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) > 10_000
    rows = json.loads((tmp_path / "rd-tiny.json").read_text())["rows"]
    ours = next(r for r in rows if r["method"] == "meshseq" and r["bits"] == 10)
    xz = next(r for r in rows if r["method"] == "xz-deltas" and r["bits"] == 10)
    text = (tmp_path / "report.md").read_text()
    assert f"**{ours['bpvf']:.2f}**" in text
    assert f"{xz['bpvf']:.2f} ({xz['bpvf'] / ours['bpvf']:.2f}×)" in text


def test_weights_study_of_a_translation(seq):
    """Every weight set sums to one, so a translation by (7, -3, 2) grid steps per frame
    is predicted exactly except at rank 0, which has no earlier neighbour: the mean
    square error component is (49 + 9 + 4) / (3 V) for every mode."""
    from bench import weights

    grid = Grid.for_frame(seq.positions[0], BITS)
    q0 = grid.quantize(seq.positions[0])
    moving = MeshSequence(np.stack([grid.dequantize(q0 + t * np.array([7, -3, 2])) for t in range(6)]), seq.faces)
    result = weights.study(moving, BITS, samples=3)
    assert result["sampled_frames"] == 3
    for mode in weights.MODES:
        assert result["modes"][mode]["mse"] == pytest.approx(62 / (3 * seq.n_vertices))


def test_small_breakdown_adds_up_to_the_stream(seq):
    """bench.small's parts: the chunk payloads are the container's, the SEGM headers
    and mode bytes as section 3.6 lays them out (one segment every 3 frames, 1.0
    syntax), and everything sums to the stream's length."""
    from bench import small
    from meshseq_format import container

    named = ms.MeshSequence(seq.positions, seq.faces, fps=seq.fps, name="tiny")
    options = ms.EncodeOptions(bits=BITS, keyframe_interval=3, references=1, extrapolation=False, low_rank=False)
    stream = ms.encode(named, options)
    parts = small.breakdown(stream, ms.encode(ms.MeshSequence(seq.positions[:1], seq.faces), options))
    _version, table = container.read_table(stream, len(stream))
    assert sum(parts.values()) == len(stream)
    assert parts["container"] == 16 + 28 * len(table) + 4
    for entry in table:
        if entry.type != b"SEGM":
            assert parts[entry.type.decode()] == entry.length
    segments = [(s, min(s + 3, seq.n_frames)) for s in range(0, seq.n_frames, 3)]
    assert parts["frame modes"] == sum(2 + (stop - start - 1) for start, stop in segments)
    assert parts["key frames"] > 0 and parts["inter frames"] > 0


def test_small_compare_on_one_grid(seq):
    """bench.small.compare: meshseq, xz-deltas and full-rank PCA lossless on the same
    grid, so PCA is compared at meshseq's own SNR; dropping META never adds bytes."""
    from bench import small

    result = small.compare(seq, BITS)
    assert result["meshseq"]["lossless_on_grid"] and result["xz"]["lossless_on_grid"]
    assert result["bare"]["bytes"] <= result["meshseq"]["bytes"]
    if result["pca"]["lossless_on_grid"]:
        assert result["pca_reference"] == result["meshseq"]["bpvf"]
    text = small.table([result])
    ratio = result["xz"]["bpvf"] / result["meshseq"]["bpvf"]
    assert f"({ratio:.2f}×)" in next(line for line in text.splitlines() if line.startswith(f"| {seq.name} |"))


def test_tolerance_study_keeps_its_tolerance_and_compares_at_equal_errors(seq):
    """bench/tolerance.py: every tolerance point within its E (the study checks it too,
    here recomputed), the same-worst-error point coded at half the grid's step."""
    result = tolerance.study(seq, [8, 10], [7, 9, 11])
    for row in result["tolerance"]:
        assert 0 < row["worst"] <= row["max_error"] == result["extent"] * 2.0 ** -row["k"]
        assert 1 <= row["ratio"] <= 3 + 1e-9
    for comparison, lossless in zip(result["comparisons"], result["lossless"], strict=True):
        assert comparison["tolerance_at_same_worst"]["max_error"] == lossless["step"] / 2


def test_tolerance_interpolates_bpvf_in_log_kg():
    curve = [{"kg_error": 1.0, "bpvf": 2.0}, {"kg_error": 0.25, "bpvf": 4.0}]
    assert tolerance.at_kg(curve, 0.5) == pytest.approx(3.0)
    assert tolerance.at_kg(curve, 2.0) is None
    crossing = [*curve, {"kg_error": 1.0, "bpvf": 1.0}]   # the KG error rises again: 0.5 is crossed twice
    assert tolerance.at_kg(crossing, 0.5) == pytest.approx(2.5)
