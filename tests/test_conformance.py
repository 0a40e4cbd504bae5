"""The conformance suite (conformance/): its files, its runner and the canonical layout.

The case files are checked by regenerating them (which also re-checks that the
built-in and the spec-literal reference decoder agree on every case); the runner by
running it on both decoders, on the reference decoder as an external command, and on
two deliberately wrong external decoders, which must fail.
"""

from __future__ import annotations

import json
import struct
import sys
import textwrap
import time
import tracemalloc

import numpy as np
import pytest

import meshseq_format as ms
from meshseq_conformance import make_cases, runner
from meshseq_conformance.canonical import Decoded, LayoutError
from meshseq.cli import main as cli_main

EXTERNAL = f"{sys.executable} -m meshseq_conformance.external_reference {{in}} {{out}}"
#: The external-command run starts one Python per case (~0.3 s each), so it takes a
#: sample of both kinds; the in-process reference run below covers every case.
EXTERNAL_SAMPLE = ["golden-grid6x6-bits10-key3-1.0", "modes-mixed", "large-motion", "fallback-keep-order",
                   "components-split-merge", "submeshes-meta", "optional-chunk-minor", "empty", "major-2",
                   "crc-segm", "short-conn", "head-vertices-2^31"]


def test_committed_cases_regenerate_byte_for_byte():
    """Regenerating (both decoders agreeing, every claim checked) gives the committed files."""
    assert make_cases.main([]) == 0


def test_manifest_lists_every_case_once_with_its_files():
    manifest = json.loads(runner.MANIFEST.read_text())
    names = [n for level in manifest["levels"].values() for n in level]
    assert len(names) == len(set(names)) == manifest["cases"]
    assert sorted(names) == sorted(p.name for p in runner.CASES.iterdir())
    total = sum(p.stat().st_size for p in runner.CASES.glob("*/*"))
    assert total < 400_000   # the suite stays small enough to ship in the package (1.2's two tools: 322 kB)
    assert {c["expect"] for c in runner.load_cases()} == {"decode", "error"}


def test_golden_case_is_the_frozen_encoder_golden():
    case = runner.load_cases(["golden-grid6x6-bits10-key3-1.0"])[0]
    assert case["path"].read_bytes() == (runner.ROOT.parent / case["frozen"]).read_bytes()


@pytest.mark.parametrize("argv", [[], ["--reference"]], ids=["meshseq_format", "reference"])
def test_runner_passes_every_case(argv, capsys):
    assert runner.main(argv) == 0
    out = capsys.readouterr().out
    n = json.loads(runner.MANIFEST.read_text())["cases"]
    assert f"{n} of {n} cases passed" in out


def test_runner_passes_the_reference_decoder_as_an_external_command(capsys):
    assert runner.main(["--decoder", EXTERNAL, "--json", "--case", *EXTERNAL_SAMPLE]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["cases"] == len(EXTERNAL_SAMPLE) and report["failed"] == 0


def _script(tmp_path, body: str) -> str:
    path = tmp_path / "decoder.py"
    path.write_text(f"import sys\nsys.path.insert(0, {str(runner.ROOT.parent)!r})\n" + textwrap.dedent(body))
    return f"{sys.executable} {path} {{in}} {{out}}"


def test_runner_fails_a_wrong_external_decoder(tmp_path, capsys):
    """One grid coordinate off by one (and positions and faces right): the case fails."""
    wrong = _script(tmp_path, """
        import sys
        from meshseq_conformance.canonical import from_reference
        from meshseq_conformance.reference import ReferenceDecodeError, decode
        try:
            d = from_reference(decode(open(sys.argv[1], "rb").read()))
        except ReferenceDecodeError as exc:
            sys.exit(f"wrong: error: {exc.kind}: {exc}")
        grid = bytearray(d.grid)
        grid[0] ^= 1
        open(sys.argv[2], "wb").write(d.to_bytes()[:12] + bytes(grid) + d.positions + d.faces)
        """)
    assert runner.main(["--decoder", wrong, "--json", "--case", "bits-6", "one-triangle", "empty"]) == 1
    rows = {r["case"]: r for r in json.loads(capsys.readouterr().out)["results"]}
    assert rows["bits-6"]["detail"] == "grid differ" and not rows["one-triangle"]["passed"]
    assert rows["empty"]["passed"]


def test_runner_fails_a_decoder_that_accepts_everything(tmp_path, capsys):
    """An empty sequence in the canonical layout for every input: both kinds of case fail."""
    lax = _script(tmp_path, "import sys\nopen(sys.argv[2], 'wb').write(bytes(12))\n")
    assert runner.main(["--decoder", lax, "--case", "one-frame", "crc-head"]) == 1
    out = capsys.readouterr().out
    assert "0 of 2 cases passed" in out and "decoded a stream that must be refused" in out


def test_runner_checks_the_error_kind_an_external_decoder_names(tmp_path, capsys):
    """Refusing every stream as corrupt fails the cases of the other kinds, and naming no
    kind fails every negative case, unless --ignore-kinds."""
    corrupt = _script(tmp_path, "import sys\nsys.exit('mydec: error: corrupt: no')\n")
    cases = ["empty", "major-2", "crc-head", "chunk-count-limit"]
    assert runner.main(["--decoder", corrupt, "--json", "--case", *cases]) == 1
    rows = {r["case"]: r for r in json.loads(capsys.readouterr().out)["results"]}
    assert {name for name, row in rows.items() if row["passed"]} == {"crc-head"}
    assert rows["major-2"]["detail"] == "refused as corrupt: exit status 1: mydec: error: corrupt: no"
    silent = _script(tmp_path, "import sys\nsys.exit(1)\n")
    assert runner.main(["--decoder", silent, "--case", *cases]) == 1
    assert "0 of 4 cases passed" in capsys.readouterr().out
    assert runner.main(["--decoder", silent, "--ignore-kinds", "--case", *cases]) == 0


def test_meshseq_conformance_subcommand(capsys):
    assert cli_main(["conformance", "--case", "keyframes", "bad-magic", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["failed"] == 0
    assert cli_main(["conformance", "--case", "no-such-case"]) == 2
    assert capsys.readouterr().err.strip() == "meshseq: error: unknown case(s): no-such-case"


def test_canonical_layout_by_hand():
    """Two frames of two vertices and one face, laid out as conformance/README.md says."""
    grid = np.array([[[1, -2, 3], [4, 5, -6]], [[7, 8, 9], [-(1 << 30), 0, 1 << 30]]])
    positions = (grid * 0.5).astype(np.float32)
    decoded = Decoded.from_arrays(grid, positions, [[1, 0, 1]])
    expected = (struct.pack("<III", 2, 2, 1) + struct.pack("<12i", *grid.ravel())
                + struct.pack("<12f", *positions.ravel()) + struct.pack("<3I", 1, 0, 1))
    assert decoded.to_bytes() == expected
    assert Decoded.from_bytes(expected) == decoded
    with pytest.raises(LayoutError):
        Decoded.from_bytes(expected[:-1])


def test_hostile_head_is_refused_at_once_without_allocating():
    """2^31 vertices or frames, and in-range counts the stream cannot hold: refused in
    well under a millisecond-scale budget, allocating almost nothing."""
    for name, kind in (("head-vertices-2^31", ms.CorruptStreamError), ("head-frames-2^31", ms.CorruptStreamError),
                       ("head-vertices-2^26", ms.LimitExceededError), ("head-frames-2^24", ms.LimitExceededError),
                       ("head-faces-2^27", ms.LimitExceededError)):
        data = runner.load_cases([name])[0]["path"].read_bytes()
        tracemalloc.start()
        start = time.perf_counter()
        with pytest.raises(kind):
            ms.decode(data)
        seconds = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert seconds < 0.05 and peak < 200_000, (name, seconds, peak)
