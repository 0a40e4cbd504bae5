"""``meshseq batch``: finding assets, converting them (checked against the inputs read
again on their own), the manifest, resuming after a rerun, a change or a kill -9, and
the same batch through a Dask LocalCluster, one of whose workers is killed."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import fcntl
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path

import numpy as np
import pytest

import meshseq_converters as converters
import meshseq_format as msq
from meshseq import batch as mb
from meshseq.cli import main
from meshseq.demo import demo_sequence

from .conftest import PROJECT_ROOT

TIMING = ("seconds", "peak_rss_bytes")


def _sequence(frames: int, resolution: int, phase: float = 0.0) -> msq.MeshSequence:
    seq = demo_sequence(frames=frames, resolution=resolution)
    return msq.MeshSequence(seq.positions + np.float32(phase), seq.faces, fps=seq.fps, name=seq.name)


def _obj_archive(path: Path, seq: msq.MeshSequence) -> None:
    frames = path.parent / (path.name + ".frames")
    converters.save(seq, str(frames) + "/")
    with tarfile.open(path, "w:gz") as tar:
        for name in sorted(os.listdir(frames)):
            tar.add(frames / name, arcname=f"run/{name}")
    shutil.rmtree(frames)


def _make_library(root: Path, resolution: int = 8, frames: int = 12, copies: int = 0) -> Path:
    """A small library of every kind of asset, plus files that are not assets."""
    (root / "clips").mkdir(parents=True)
    converters.save(_sequence(frames, resolution), root / "clips" / "tentacle.npz")
    converters.save(_sequence(frames, resolution, 0.5), root / "clips" / "wave.glb")
    converters.save(_sequence(frames, resolution, 1.0), str(root / "frames" / "walk") + "/")
    (root / "archives").mkdir()
    _obj_archive(root / "archives" / "run.obj.tar.gz", _sequence(frames, resolution, 1.5))
    (root / "caches").mkdir()
    cached = _sequence(frames, resolution, 2.0)
    converters.save(cached, root / "caches" / "bend.pc2")
    converters.save(msq.MeshSequence(cached.positions[:1], cached.faces), root / "caches" / "bend.obj")
    for k in range(copies):
        converters.save(_sequence(frames, resolution, 3.0 + k), root / "clips" / f"copy{k}.npz")
    (root / "README.md").write_text("not an asset\n")
    converters.save(_sequence(3, 4), root / "clips" / ".hidden.npz")
    (root / "old").mkdir()
    (root / "old" / "earlier.msq").write_bytes(msq.encode(_sequence(3, 4)))
    return root


EXPECTED = {"archives/run.msq": "obj-archive", "caches/bend.msq": "pc2", "clips/tentacle.msq": "npz",
            "clips/wave.msq": "gltf", "frames/walk.msq": "obj"}


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> Path:
    return _make_library(tmp_path_factory.mktemp("library") / "lib")


def _reference(record: dict) -> msq.MeshSequence:
    """The input of a record, read again by the converters on their own."""
    return converters.load(record["input"], base=record["base"])


def _check_output(record: dict, outdir: Path) -> None:
    """The output file is what the record says and decodes to the input within half a step."""
    assert record["status"] == "ok", record.get("error")
    data = (outdir / record["output"]).read_bytes()
    assert len(data) == record["bytes"]
    assert hashlib.sha256(data).hexdigest() == record["output_sha256"]
    stream = converters.gltf_extension.stream(data) if record["output"].endswith(".msq.glb") else data
    decoded, original = msq.decode(stream), _reference(record)
    assert (record["frames"], record["vertices"]) == original.positions.shape[:2]
    step = msq.inspect(stream)["step"]
    tolerance = 0.5 * step * (1 + 1e-6) + float(np.abs(original.positions).max()) * 2.0 ** -23
    assert np.abs(decoded.positions - original.positions).max() <= tolerance, record["output"]
    assert record["bpvf"] == pytest.approx(8 * len(data) / (record["frames"] * record["vertices"]))


def _stable(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING + ("skipped",)} for r in records]


def _manifest(outdir: Path) -> list[dict]:
    return [json.loads(line) for line in (outdir / mb.MANIFEST).read_text().splitlines()]


# ---------------------------------------------------------------- finding assets

def test_find_assets_kinds_and_mirrored_outputs(library):
    assets = mb.find_assets([library], library.parent / "out")
    assert {a.output: a.kind for a in assets} == EXPECTED
    cache = next(a for a in assets if a.kind == "pc2")
    assert cache.base == str(library / "caches" / "bend.obj")
    assert cache.files == (str(library / "caches" / "bend.pc2"), cache.base)
    walk = next(a for a in assets if a.output == "frames/walk.msq")
    assert len(walk.files) == 12 and walk.path == str(library / "frames" / "walk")


def test_find_assets_globs_files_and_format(library):
    options = mb.ConvertOptions(format="msq.glb")
    assets = mb.find_assets([str(library / "clips" / "*.npz"), library / "frames"], "out", options)
    # the common folder of clips/ and frames/walk's parent is the library
    assert [a.output for a in assets] == ["clips/tentacle.msq.glb", "frames/walk.msq.glb"]
    with pytest.raises(msq.InvalidOptionsError, match="no file matches"):
        mb.find_assets([str(library / "*.nothing")], "out")
    with pytest.raises(msq.InvalidOptionsError, match="not a file meshseq converts"):
        mb.find_assets([library / "README.md"], "out")
    with pytest.raises(FileNotFoundError):
        mb.find_assets([library / "missing.glb"], "out")


def test_colliding_outputs_keep_whole_names(tmp_path):
    seq = _sequence(4, 4)
    converters.save(seq, tmp_path / "a.glb")
    converters.save(seq, tmp_path / "a.gltf")
    converters.save(seq, tmp_path / "b.npz")
    assert [a.output for a in mb.find_assets([tmp_path], tmp_path / "out")] == ["a.glb.msq", "a.gltf.msq", "b.msq"]


def test_point_cache_without_base_and_mixed_folder_are_problems(tmp_path):
    seq = _sequence(4, 4)
    converters.save(seq, tmp_path / "lonely.pc2")
    converters.save(seq, str(tmp_path / "mixed") + "/")
    converters.save(seq, tmp_path / "mixed" / "cache.mdd")
    converters.save(msq.MeshSequence(seq.positions[:1], seq.faces), tmp_path / "mixed" / "cache.obj")
    problems = {a.output: a.problem for a in mb.find_assets([tmp_path], tmp_path / "out")}
    assert "needs its base mesh" in problems["lonely.msq"]
    assert problems["mixed/cache.msq"] is None
    assert "holds OBJ frames and point-cache base meshes (cache.obj)" in problems["mixed.msq"]


def test_manifest_source_with_per_asset_options(library, tmp_path):
    listing = tmp_path / "assets.jsonl"
    lines = [{"input": str(library / "clips" / "tentacle.npz"), "bits": 9, "keyframe_interval": 4},
             {"input": str(library / "caches" / "bend.pc2"), "base": str(library / "caches" / "bend.obj"),
              "output": "shots/bend.msq", "thresholds": [0.2, 0.6]},
             {"input": str(library / "frames" / "walk"), "format": "msq.glb"},
             {"input": str(library / "clips" / "wave.glb"), "space": "local", "fps": 24}]
    listing.write_text("\n".join(json.dumps(x) for x in lines) + "\n\n")
    assets = {a.output: a for a in mb.find_assets([listing], tmp_path / "out")}
    assert set(assets) == {"clips/tentacle.msq", "shots/bend.msq", "frames/walk.msq.glb", "clips/wave.msq"}
    assert assets["clips/wave.msq"].options.inputs == (("space", "local"),)
    assert assets["clips/wave.msq"].options.as_dict()["fps"] == 24
    assert assets["clips/tentacle.msq"].options.encode == msq.EncodeOptions(bits=9, keyframe_interval=4)
    assert assets["shots/bend.msq"].options.encode.thresholds == (0.2, 0.6)
    assert assets["frames/walk.msq.glb"].kind == "obj"
    listing.write_text(json.dumps({"input": "x.npz", "bitz": 9}) + "\n")
    with pytest.raises(msq.InvalidOptionsError, match=r"assets.jsonl:1: unknown option\(s\) bitz"):
        mb.find_assets([listing], tmp_path / "out")
    listing.write_text(json.dumps({"input": str(library / "clips" / "tentacle.npz"), "bits": 30}) + "\n")
    with pytest.raises(msq.InvalidOptionsError, match="assets.jsonl:1: bits must be"):
        mb.find_assets([listing], tmp_path / "out")
    listing.write_text(json.dumps({"input": str(library / "clips" / "tentacle.npz"), "output": "../x.msq"}) + "\n")
    with pytest.raises(msq.InvalidOptionsError, match="inside the output folder"):
        mb.find_assets([listing], tmp_path / "out")


def test_input_digest_is_sha256sum_of_the_files(library):
    assets = {a.output: a for a in mb.find_assets([library], library.parent / "out")}
    npz = library / "clips" / "tentacle.npz"
    assert mb.input_digest(assets["clips/tentacle.msq"]) == (
        npz.stat().st_size, hashlib.sha256(npz.read_bytes()).hexdigest())
    walk = library / "frames" / "walk"
    listing = "".join(f"{hashlib.sha256((walk / n).read_bytes()).hexdigest()}  {n}\n"
                      for n in sorted(os.listdir(walk)))
    assert mb.input_digest(assets["frames/walk.msq"])[1] == hashlib.sha256(listing.encode()).hexdigest()


def test_memory_estimates_grow_with_the_asset(library, tmp_path):
    small = mb.find_assets([library / "clips" / "tentacle.npz"], tmp_path)[0]
    converters.save(_sequence(40, 24), tmp_path / "big.npz")
    big = mb.find_assets([tmp_path / "big.npz"], tmp_path / "out")[0]
    frames, vertices = 40, _sequence(1, 24).n_vertices
    assert mb.estimate_memory(big) - mb.estimate_memory(small) > 200 * frames * vertices * 0.9
    for asset in mb.find_assets([library], tmp_path / "out"):
        assert mb.estimate_memory(asset) > mb.estimate_memory(small) * 0.99


# ---------------------------------------------------------------- converting

def test_batch_converts_every_kind(library, tmp_path):
    records = mb.batch([library], tmp_path / "out", msq.EncodeOptions(bits=10), jobs=1)
    assert [r["output"] for r in records] == sorted(EXPECTED)
    for record in records:
        _check_output(record, tmp_path / "out")
        assert record["options"]["bits"] == 10 and record["encoder"] == mb.encoder_version()
        assert record["input_bytes"] == sum(os.path.getsize(f) for f in
                                            next(a for a in mb.find_assets([library], tmp_path / "out")
                                                 if a.output == record["output"]).files)
    assert _stable(_manifest(tmp_path / "out")) == _stable(records)


def test_input_options_reach_only_the_formats_that_take_them(library, tmp_path, capsys):
    assert main(["batch", str(library), "-o", str(tmp_path), "--jobs", "1", "--node", "nosuch", "--json"]) == 1
    records = {r["output"]: r for r in json.loads(capsys.readouterr().out)["records"]}
    assert records["clips/wave.msq"]["status"] == "error" and "nosuch" in records["clips/wave.msq"]["error"]["message"]
    assert all(r["status"] == "ok" for o, r in records.items() if o != "clips/wave.msq")
    assert records["clips/tentacle.msq"]["options"]["node"] == "nosuch"


def test_batch_through_a_users_executor(library, tmp_path):
    with cf.ThreadPoolExecutor(2) as executor:
        records = mb.batch([library], tmp_path, executor=executor)
    assert [r["output"] for r in records] == sorted(EXPECTED)
    for record in records:
        _check_output(record, tmp_path)


def test_batch_msq_glb_format(library, tmp_path):
    options = mb.ConvertOptions(format="msq.glb", gltf_fallback=True)
    (record,) = mb.batch([library / "clips" / "wave.glb"], tmp_path, options, jobs=1)
    _check_output(record, tmp_path)
    assert record["output"] == "wave.msq.glb" and record["options"]["gltf_fallback"] is True


def test_batch_msq_glb_of_a_gltf_asset_is_the_whole_asset(shared, tmp_path):
    """A glTF source becomes the file ``meshseq encode X.glb -o X.msq.glb`` writes
    (gltf_extension.encode_asset): material, texture and image kept, the record's
    figures those of its stream against the asset's sampled deformation."""
    source = shared("gltf/CesiumMan/CesiumMan.glb")
    options = mb.ConvertOptions(encode=msq.EncodeOptions(bits=10), format="msq.glb")
    (record,) = mb.batch([source], tmp_path, options, jobs=1)
    assert record["status"] == "ok", record.get("error")
    data = (tmp_path / record["output"]).read_bytes()
    assert data == converters.gltf_extension.encode_asset(source, msq.EncodeOptions(bits=10))
    document, _binary = converters.gltf.parse_container(data, "output")
    original, _ = converters.gltf.parse_container(source.read_bytes(), "source")
    for kind in ("materials", "textures", "images"):
        assert len(document[kind]) == len(original[kind]) == 1
    stream = converters.gltf_extension.stream(data)
    assert (record["frames"], record["vertices"]) == (msq.inspect(stream)["frames"], msq.inspect(stream)["vertices"])
    assert 0 < record["max_error"] <= 0.5 * record["step"] * np.sqrt(3) * (1 + 1e-6)


def test_batch_msq_glb_of_a_gltf_asset_refuses_scene_options(library, tmp_path):
    options = mb.ConvertOptions(format="msq.glb", inputs={"animation": "0"})
    (record,) = mb.batch([library / "clips" / "wave.glb"], tmp_path, options, jobs=1)
    assert record["status"] == "error" and record["error"]["kind"] == "InvalidOptionsError"
    assert record["error"]["message"].startswith("animation: a .msq.glb from a glTF asset carries every animation")


def test_batch_from_a_script_read_on_stdin(library, tmp_path):
    """``python - < script``: the spawned workers do not try to run "<stdin>" again
    (each died before, every asset recorded as WorkerDied)."""
    script = (f"from meshseq.batch import batch\n"
              f"records = batch([{str(library / 'clips')!r}], {str(tmp_path / 'out')!r}, jobs=2)\n"
              f"print(sorted(r['status'] for r in records))\n")
    done = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, cwd=tmp_path,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "['ok', 'ok']"
    for record in _manifest(tmp_path / "out"):
        _check_output(record, tmp_path / "out")


def _bad_files(folder: Path) -> None:
    """A truncated .glb, an OBJ archive whose second frame has fewer vertices, and an
    xz archive whose data after the magic bytes is garbage."""
    folder.mkdir(parents=True, exist_ok=True)
    whole = folder / "whole.glb"
    converters.save(_sequence(6, 6), whole)
    data = whole.read_bytes()
    whole.unlink()
    (folder / "truncated.glb").write_bytes(data[: len(data) // 2])
    seq = _sequence(3, 6)
    frames = folder / "frames"
    converters.save(seq, str(frames) + "/")
    (frames / "frame_0001.obj").unlink()
    converters.save(_sequence(1, 5), frames / "frame_0001.obj")
    with tarfile.open(folder / "mismatched.tar.xz", "w:xz") as tar:
        for name in sorted(os.listdir(frames)):
            tar.add(frames / name, arcname=name)
    shutil.rmtree(frames)
    (folder / "garbage.tar.xz").write_bytes(b"\xfd7zXZ\x00" + bytes(range(256)) * 8)


def test_real_data_and_bad_files_in_a_pool(shared, tmp_path):
    """Real samples beside broken files: every good asset converted and within half a
    step of its input, each bad one recorded with its error (the full library is
    bench/batch.py's)."""
    _bad_files(tmp_path / "bad")
    sources = [shared("gltf/CesiumMan/CesiumMan.glb"), shared("gltf/AnimatedMorphCube/AnimatedMorphCube.glb"),
               shared("seq/lion-poses/lion-poses.tgz"), tmp_path / "bad"]
    records = mb.batch(sources, tmp_path / "out", jobs=2)
    by_name = {os.path.basename(r["input"]): r for r in records}
    assert set(by_name) == {"CesiumMan.glb", "AnimatedMorphCube.glb", "lion-poses.tgz", "truncated.glb",
                            "mismatched.tar.xz", "garbage.tar.xz"}
    for name in ("CesiumMan.glb", "AnimatedMorphCube.glb", "lion-poses.tgz"):
        _check_output(by_name[name], tmp_path / "out")
        assert by_name[name]["input_sha256"] == hashlib.sha256(Path(by_name[name]["input"]).read_bytes()).hexdigest()
    assert by_name["lion-poses.tgz"]["kg_error"] == pytest.approx(0.0410, abs=5e-5)  # the README's figure
    for name in ("truncated.glb", "mismatched.tar.xz", "garbage.tar.xz"):
        assert by_name[name]["status"] == "error"
        assert by_name[name]["error"]["kind"] == "InputFormatError"
        assert not (tmp_path / "out" / by_name[name]["output"]).exists()
    assert "frame 1 has 81 vertices" in by_name["mismatched.tar.xz"]["error"]["message"]
    assert "truncated GLB" in by_name["truncated.glb"]["error"]["message"]
    assert "cannot read the archive" in by_name["garbage.tar.xz"]["error"]["message"]
    assert mb.summary(records)["failed"] == 3


def test_command_line_exit_status_table_and_json(tmp_path, capsys):
    _bad_files(tmp_path / "lib")
    converters.save(_sequence(4, 4), tmp_path / "lib" / "good.npz")
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "lib"), "-o", str(out), "--jobs", "1", "--bits", "9"]) == 1
    printed = capsys.readouterr()
    assert "4 assets: 1 converted, 0 unchanged, 3 failed" in printed.out
    assert "truncated.msq: InputFormatError:" in printed.out
    assert "meshseq batch: [4/4]" in printed.err  # one line per asset when stderr is not a terminal
    assert main(["batch", str(tmp_path / "lib" / "good.npz"), "-o", str(out), "--jobs", "1", "--bits", "9",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["summary"]["unchanged"] == 1 and report["records"][0]["options"]["bits"] == 9
    for argv, message in ((["--base", "x.obj"], "--base does not apply"),
                          (["--dask-local", "2", "--jobs", "2"], "--jobs and --memory size the local"),
                          (["--memory", "lots"], "must be an amount of memory")):
        assert main(["batch", str(tmp_path / "lib"), "-o", str(out), *argv]) == 2
        assert message in capsys.readouterr().err


def test_admission_keeps_a_large_asset_alone_and_fills_with_what_fits():
    def asset(name: str) -> mb.Asset:
        return mb.Asset(name, "npz", (name,), name, mb.ConvertOptions())

    big, smalls = asset("big"), [asset(f"small{k}") for k in range(4)]
    estimates = {"big": 900, **{a.output: 200 for a in smalls}}
    pending = [big, *smalls]
    assert mb._admit(pending, [], estimates, 4, 1000, {}) == [big]  # nothing else fits beside it
    assert mb._admit(smalls, [], estimates, 4, 1000, {}) == smalls  # 800 of 1000
    assert mb._admit(smalls, [], estimates, 2, 1000, {}) == smalls[:2]  # no more than the workers
    assert mb._admit(smalls[1:], [smalls[0]], estimates, 4, 500, {}) == smalls[1:2]
    huge = {**estimates, "big": 5000}
    assert mb._admit(pending, [], huge, 4, 1000, {}) == [big]  # larger than the budget: alone
    assert mb._admit([big, *smalls[1:]], [smalls[0]], huge, 4, 1000, {}) == smalls[1:4]  # big waits
    assert mb._admit(smalls, [], estimates, 4, 1000, {"small0": 1}) == [smalls[0]]  # a suspect runs alone
    assert mb._admit(smalls[1:], [smalls[0]], estimates, 4, 1000, {"small0": 1}) == []


class _KillPoolWorker:
    """At the first finished asset, SIGKILL one of the pool's worker processes; with
    ``pools``, return only once the newest pool has noticed the death, so that the
    batch's next submission meets a broken pool (a race the batch once lost now and then)."""

    killed: int | None = None

    def __init__(self, pools: list | None = None) -> None:
        self.pools = pools

    def planned(self, total: int, unchanged: int) -> None:
        pass

    def finished(self, record: dict) -> None:
        import multiprocessing
        if self.killed is None:
            self.killed = multiprocessing.active_children()[0].pid
            os.kill(self.killed, signal.SIGKILL)
            deadline = time.monotonic() + 30
            while self.pools and not self.pools[-1]._broken and time.monotonic() < deadline:
                time.sleep(0.05)  # ProcessPoolExecutor's own flag: set when it sees the death


@pytest.mark.parametrize("noticed_first", [False, True], ids=["any-moment", "pool-noticed-first"])
def test_pool_worker_killed_midway_loses_and_duplicates_nothing(tmp_path, monkeypatch, noticed_first):
    pools = []

    class CountedPool(cf.ProcessPoolExecutor):
        def __init__(self, *args, **kwargs) -> None:
            pools.append(self)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(mb.cf, "ProcessPoolExecutor", CountedPool)
    lib = _make_library(tmp_path / "lib", resolution=12, frames=24, copies=3)
    killer = _KillPoolWorker(pools if noticed_first else None)
    records = mb.batch([lib], tmp_path / "out", jobs=2, progress=killer)
    assert killer.killed is not None and len(pools) >= 2  # the broken pool was replaced
    outputs = [r["output"] for r in records]
    assert len(outputs) == len(set(outputs)) == len(EXPECTED) + 3
    for record in records:
        _check_output(record, tmp_path / "out")
    assert sorted(r["output"] for r in _manifest(tmp_path / "out")) == sorted(outputs)


# ---------------------------------------------------------------- resuming

def test_rerun_skips_and_redoes_only_what_changed(library, tmp_path):
    lib = shutil.copytree(library, tmp_path / "lib")
    out = tmp_path / "out"
    first = mb.batch([lib], out, jobs=1)
    mtimes = {p: p.stat().st_mtime_ns for p in out.rglob("*.msq")}
    again = mb.batch([lib], out, jobs=1)
    assert all(r.get("skipped") for r in again) and _stable(again) == _stable(first)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.msq")} == mtimes

    converters.save(_sequence(12, 8, 7.0), lib / "clips" / "tentacle.npz")  # a changed input
    (out / "frames" / "walk.msq").write_bytes(b"damaged")  # a damaged output
    third = {r["output"]: r for r in mb.batch([lib], out, jobs=1)}
    redone = {o for o, r in third.items() if not r.get("skipped")}
    assert redone == {"clips/tentacle.msq", "frames/walk.msq"}
    for output in redone:
        _check_output(third[output], out)
    assert len(_manifest(out)) == len(EXPECTED)

    fourth = mb.batch([lib], out, msq.EncodeOptions(bits=9), jobs=1)  # new options: everything again
    assert not any(r.get("skipped") for r in fourth)


def test_failed_assets_are_retried_and_torn_lines_ignored(tmp_path):
    _bad_files(tmp_path / "lib")
    converters.save(_sequence(4, 4), tmp_path / "lib" / "good.npz")
    out = tmp_path / "out"
    mb.batch([tmp_path / "lib"], out, jobs=1)
    with open(out / mb.MANIFEST, "a") as f:
        f.write('{"input": "half a rec')  # what a kill during a write could leave
    records = {r["output"]: r for r in mb.batch([tmp_path / "lib"], out, jobs=1)}
    assert records["good.msq"].get("skipped")
    assert not records["truncated.msq"].get("skipped") and records["truncated.msq"]["status"] == "error"
    assert all(json.loads(line) for line in (out / mb.MANIFEST).read_text().splitlines())


def test_one_batch_at_a_time_per_output_folder(library, tmp_path):
    tmp_path.joinpath(mb.LOCK).touch()
    with open(tmp_path / mb.LOCK) as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(BlockingIOError, match="another meshseq batch"):
            mb.batch([library / "clips" / "tentacle.npz"], tmp_path, jobs=1)


def _batch_process(sources: list[Path], out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "meshseq", "batch", *map(str, sources), "-o", str(out),
                             "--jobs", "2"], cwd=PROJECT_ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name not in (mb.MANIFEST, mb.LOCK)}


def _records_written(out: Path) -> int:
    with contextlib.suppress(FileNotFoundError):
        return (out / mb.MANIFEST).read_bytes().count(b"\n")
    return 0


def test_kill_9_then_rerun_equals_an_uninterrupted_run(tmp_path):
    """The batch and its workers are killed once a random number of assets (at least
    one, not all) are in the manifest; a rerun completes it."""
    lib = _make_library(tmp_path / "lib", resolution=16, frames=30, copies=3)
    reference = _batch_process([lib], tmp_path / "reference")
    assert reference.wait(timeout=600) == 0, reference.stderr.read().decode()
    total = len(_manifest(tmp_path / "reference"))
    kill_at = random.randint(1, total - 2)
    killed = _batch_process([lib], tmp_path / "resumed")
    while _records_written(tmp_path / "resumed") < kill_at and killed.poll() is None:
        time.sleep(0.005)
    os.killpg(killed.pid, signal.SIGKILL)
    killed.wait()
    written = _records_written(tmp_path / "resumed")
    resumed = _batch_process([lib], tmp_path / "resumed")
    assert resumed.wait(timeout=600) == 0, resumed.stderr.read().decode()
    context = f"killed with {written} of {total} records written"
    assert 0 < written < total, context
    assert _files(tmp_path / "resumed") == _files(tmp_path / "reference"), context
    assert _stable(_manifest(tmp_path / "resumed")) == _stable(_manifest(tmp_path / "reference")), context


# ---------------------------------------------------------------- Dask

def _require_distributed():
    try:
        import distributed
    except ImportError:
        message = "distributed is not installed (the 'cluster' extra: pip install 'meshseq[cluster]')"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message + " (CI=true: .ci/run installs it)")
        pytest.skip(message)
    return distributed


@pytest.fixture(scope="module")
def dask_local():
    _require_distributed()
    with mb.dask_client(local_workers=2) as client:
        yield client


def test_dask_local_cluster_gives_the_local_pool_records(library, dask_local, tmp_path):
    local = mb.batch([library], tmp_path / "local", jobs=1)
    dask = mb.batch([library], tmp_path / "dask", executor=dask_local)
    assert _stable(dask) == _stable(local)
    assert _files(tmp_path / "dask") == _files(tmp_path / "local")
    assert all(0 < r["memory_estimate"] for r in dask)


def test_command_line_on_a_dask_scheduler(library, dask_local, tmp_path, capsys):
    assert mb._memory_resource(dask_local) > 0  # LocalCluster workers declare MEMORY: tasks ask for theirs
    address = dask_local.scheduler.address
    assert main(["batch", str(library), "-o", str(tmp_path), "--scheduler", address, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["summary"]["converted"] == len(EXPECTED)
    for record in report["records"]:
        _check_output(record, tmp_path)


class _KillOneWorker:
    """At the first finished asset, SIGKILL a worker process that is converting one."""

    def __init__(self, client) -> None:
        self.client, self.killed = client, None

    def planned(self, total: int, unchanged: int) -> None:
        pass

    def finished(self, record: dict) -> None:
        if self.killed is None:
            busy = [w for w, keys in self.client.processing().items() if keys]
            pids = self.client.run(os.getpid, workers=busy[:1])
            self.killed = next(iter(pids.values()))
            os.kill(self.killed, signal.SIGKILL)


def test_dask_worker_killed_midway_loses_and_duplicates_nothing(dask_local, tmp_path):
    lib = _make_library(tmp_path / "lib", resolution=12, frames=24, copies=5)
    killer = _KillOneWorker(dask_local)
    records = mb.batch([lib], tmp_path / "out", executor=dask_local, progress=killer)
    assert killer.killed is not None
    with pytest.raises(ProcessLookupError):
        os.kill(killer.killed, 0)
    outputs = [r["output"] for r in records]
    assert len(outputs) == len(set(outputs)) == len(EXPECTED) + 5
    for record in records:
        _check_output(record, tmp_path / "out")
    assert sorted(r["output"] for r in _manifest(tmp_path / "out")) == sorted(outputs)
    dask_local.wait_for_workers(2, timeout=60)  # the nanny restarted it, for the next test
