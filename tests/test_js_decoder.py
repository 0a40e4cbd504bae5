"""The JavaScript decoder (js/packages/decoder, written from spec/): its node unit tests,
its committed build, the whole conformance suite through its command line, and a
differential fuzz against the built-in decoder."""

from __future__ import annotations

import subprocess
import sys

import pytest

from meshseq_conformance import differential, runner

from .conftest import PROJECT_ROOT, node_package

DECODER = PROJECT_ROOT / "js" / "packages" / "decoder"


@pytest.fixture(scope="module")
def node():
    """The workspace installed by `npm ci` (typescript and esbuild for the build check)."""
    node_package("@meshseq/decoder")
    node_package("esbuild")
    node_package("typescript")


def _run(args: list[str], timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=PROJECT_ROOT, capture_output=True, text=True, timeout=timeout)


def test_node_unit_tests(node):
    """Range coder, varints, CRC and container against hand-worked bytes; streaming
    against whole decoding."""
    proc = _run(["node", "--test", *map(str, sorted((DECODER / "test").glob("*.test.mjs")))])
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "# fail 0" in proc.stdout


def test_committed_build_matches_sources(node):
    """dist/ is committed (the decoder runs from a clean checkout); rebuilding gives it."""
    proc = _run(["node", str(DECODER / "build.mjs"), "--check"])
    assert proc.returncode == 0, proc.stderr


def test_every_conformance_case_passes_through_the_cli(node):
    cases = runner.load_cases()
    decode = runner.decoders.external(f"node {DECODER / 'cli.mjs'} {{in}} {{out}}")
    failed = [row for row in (runner.check_case(case, decode) for case in cases) if not row["passed"]]
    assert not failed, failed
    assert len(cases) == len(list((PROJECT_ROOT / "conformance" / "cases").iterdir()))


def test_cli_refuses_with_one_line_and_no_output(node, tmp_path):
    bad = tmp_path / "bad.msq"
    bad.write_bytes(b"\x89MSQ\r\n\x1a\n\x01\x00")  # version 1.0, then the stream ends
    out = tmp_path / "out.bin"
    proc = _run(["node", str(DECODER / "cli.mjs"), str(bad), str(out)])
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines() == ["meshseq-decode: corrupt: container: truncated"]
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_differential_fuzz_against_the_builtin_decoder(node):
    """A short run in CI; the 10,000-input run is in js/packages/decoder/README.md."""
    summary = differential.run(count=400, seed=3)
    assert summary["findings"] == []
    assert sum(summary["comparison"].values()) == 400
    # The mutations reach both acceptance and refusal.
    assert summary["outcomes"].get("decoded", 0) > 0 and summary["outcomes"].get("corrupt", 0) > 0


def test_differential_reports_a_disagreement(node, tmp_path):
    """The comparison itself: a batch decoder that accepts everything is caught."""
    fake = tmp_path / "accept_all.py"
    fake.write_text(
        "import sys, struct, json\n"
        "while (h := sys.stdin.buffer.read(4)):\n"
        "    sys.stdin.buffer.read(struct.unpack('<I', h)[0])\n"
        "    print(json.dumps({'outcome': 'decoded', 'grid_sha256': '', 'positions_sha256': '',\n"
        "                      'faces_sha256': ''}), flush=True)\n")
    summary = differential.run(count=30, seed=3, command=f"{sys.executable} {fake}")
    kinds = {f["finding"] for f in summary["findings"]}
    assert kinds == {"accept", "hash"} or kinds == {"accept"}
