"""The numba kernels (``meshseq_format.kernels``): numba is imported on the first kernel
call only, and the compiled code is cached in the per-user directory, never beside the
sources (where it once shadowed an editable install)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from meshseq_format import kernels

from .conftest import PROJECT_ROOT

IMPORTS = """
import json, sys
import meshseq.cli
meshseq.cli.build_parser()
parser = {name: name in sys.modules for name in ("numba", "scipy", "pygltflib", "numpy")}
import meshseq_format.decoder, meshseq_format.encoder, meshseq_converters
library = {name: name in sys.modules for name in ("numba", "scipy", "pygltflib")}
print(json.dumps({"parser": parser, "library": library}))
"""

KERNEL = """
import json
import numpy as np
from meshseq_format import kernels
from meshseq_format.quantize import Grid
compiled = []
kernels.on_compile(lambda: compiled.append(1))
out = np.zeros((2, 3), np.float32)
Grid((1.0, 2.0, 3.0), 0.5, 8).dequantize_scatter(np.array([[0, 0, 0], [2, 4, 6]]), np.array([1, 0]), out)
print(json.dumps({"out": out.tolist(), "compiled": bool(compiled), "cache": str(kernels.cache_dir())}))
"""


def run_python(code: str, **env: str) -> dict:
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environment.update(env)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment,
                          cwd=PROJECT_ROOT, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_importing_the_library_needs_no_numba_and_the_command_line_parser_no_numpy():
    loaded = run_python(IMPORTS)
    assert loaded["parser"] == {"numba": False, "scipy": False, "pygltflib": False, "numpy": False}
    assert loaded["library"] == {"numba": False, "scipy": False, "pygltflib": False}


def test_kernels_compile_once_into_the_per_user_cache(tmp_path):
    package = PROJECT_ROOT / "meshseq_format"
    before = {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")}
    cold = run_python(KERNEL, XDG_CACHE_HOME=str(tmp_path))
    # out[order] = origin + q * step
    assert cold["out"] == [[2.0, 4.0, 6.0], [1.0, 2.0, 3.0]]
    assert cold["compiled"] and Path(cold["cache"]) == tmp_path / "meshseq" / "numba"
    assert any(p.name.startswith("quantize._dequantize_scatter") for p in (tmp_path / "meshseq").rglob("*.nbi"))
    assert {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")} == before
    warm = run_python(KERNEL, XDG_CACHE_HOME=str(tmp_path))
    assert warm["out"] == cold["out"] and not warm["compiled"]


def test_numba_cache_dir_is_honoured(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert kernels.cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert kernels.cache_dir() == tmp_path / "meshseq" / "numba"
