"""The numba kernels (``meshseq_format.kernels``): numba is imported on the first kernel
call only, and the compiled code is cached in the per-user directory, one folder per
package version, never beside the sources (where it once shadowed an editable install),
also when that directory cannot be written; ``meshseq cache --clear`` removes it."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from meshseq.cli import main
from meshseq_format import __version__, kernels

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


INFO = """
import contextlib, io, json, sys
from meshseq.cli import main
with contextlib.redirect_stdout(io.StringIO()) as out:
    code = main(["info", sys.argv[1]])
loaded = {name: name in sys.modules for name in ("numpy", "numba", "meshseq_converters")}
print(json.dumps({"code": code, "out": out.getvalue(), "loaded": loaded}))
"""


def test_info_on_a_stream_imports_no_numpy_and_no_converters(tmp_path):
    import meshseq_format as ms
    from meshseq.demo import demo_sequence

    ms.write(tmp_path / "x.msq", demo_sequence(frames=3, resolution=6))
    done = subprocess.run([sys.executable, "-c", INFO, str(tmp_path / "x.msq")], capture_output=True, text=True,
                          cwd=PROJECT_ROOT, timeout=600)
    result = json.loads(done.stdout)
    assert result["code"] == 0 and "frames     3 at 30 fps" in result["out"], done.stderr
    assert result["loaded"] == {"numpy": False, "numba": False, "meshseq_converters": False}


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
    assert cold["compiled"] and Path(cold["cache"]).parent == tmp_path / "meshseq" / "numba"
    assert Path(cold["cache"]).name.startswith(f"{__version__}-")
    assert any(p.name.startswith("quantize._dequantize_scatter") for p in (tmp_path / "meshseq").rglob("*.nbi"))
    assert {p for p in package.rglob("*") if p.suffix in (".nbi", ".nbc")} == before
    warm = run_python(KERNEL, XDG_CACHE_HOME=str(tmp_path))
    assert warm["out"] == cold["out"] and not warm["compiled"]


def test_numba_cache_dir_is_honoured(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert kernels.cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert kernels.cache_dir().parent == tmp_path / "meshseq" / "numba"
    assert kernels.cache_dir().name.startswith(f"{__version__}-")


def test_every_module_whose_kernels_others_use_is_in_the_cache_folders_name():
    """numba does not see edits of a kernel that a kernel of another file calls or
    inlines; those files' digest names the cache folder, so the list must be complete."""
    package = PROJECT_ROOT / "meshseq_format"
    defined = {}
    for path in package.glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and any("njit" in ast.unparse(d) for d in node.decorator_list):
                defined.setdefault(path.stem, set()).add(node.name)
    providers = set()
    for path in package.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module in defined:
                if any(alias.name in defined[node.module] for alias in node.names):
                    providers.add(node.module)
    assert providers and providers <= set(kernels.SHARED_KERNEL_MODULES)


def test_editing_a_shared_kernel_module_moves_the_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    for name in kernels.SHARED_KERNEL_MODULES:
        (tmp_path / f"{name}.py").write_bytes((PROJECT_ROOT / "meshseq_format" / f"{name}.py").read_bytes())
    monkeypatch.setattr(kernels, "__file__", str(tmp_path / "kernels.py"))
    before = kernels.cache_dir()
    assert before == tmp_path / "cache" / "meshseq" / "numba" / before.name
    with open(tmp_path / "quantize.py", "a") as source:
        source.write("\n# an edit\n")
    assert kernels.cache_dir() != before and kernels.cache_dir().parent == before.parent
    monkeypatch.setattr(kernels, "__file__", str(tmp_path / "no-such-folder" / "kernels.py"))
    assert kernels.cache_dir().name == f"{__version__}-nosource"


def package_caches() -> set[Path]:
    return {p for p in (PROJECT_ROOT / "meshseq_format").rglob("*") if p.suffix in (".nbi", ".nbc")}


def test_an_unwritable_cache_directory_never_puts_the_cache_beside_the_sources(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("the cache directory cannot be made below a file (also for root)")
    before = package_caches()
    run = run_python(KERNEL, XDG_CACHE_HOME=str(blocker))
    assert run["out"] == [[2.0, 4.0, 6.0], [1.0, 2.0, 3.0]] and run["compiled"]
    assert Path(run["cache"]).name.startswith("meshseq-numba-") and not Path(run["cache"]).exists()  # gone at exit
    assert package_caches() == before


def test_cache_command_lists_and_clears_every_version_but_not_numba_cache_dir(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    mine = tmp_path / "mine"
    (mine / "kept.nbi").parent.mkdir()
    (mine / "kept.nbi").write_bytes(b"x")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(mine))
    root = tmp_path / "cache" / "meshseq" / "numba"
    for version, size in (("0.0.9", 300), (__version__, 20)):
        (root / version / "meshseq_format_0123").mkdir(parents=True)
        (root / version / "meshseq_format_0123" / "k.nbc").write_bytes(b"\0" * size)
    assert main(["cache"]) == 0
    listed = capsys.readouterr().out
    assert f"{root}: 2 folder(s)" in listed and "0.0.9" in listed and "300 bytes" in listed and str(mine) in listed
    assert main(["cache", "--clear"]) == 0
    assert f"removed {root} (320 bytes)" in capsys.readouterr().out
    assert not root.exists() and (mine / "kept.nbi").exists()


@pytest.mark.parametrize("command", [["encode", "{frames}", "-o", "{tmp}/x.msq"],
                                     ["convert", "{tmp}/in.msq", "{tmp}/out.npz"]])
def test_a_first_run_says_so_before_importing_numpy_and_numba(tmp_path, command):
    """The order of the child's stderr shows it: ``-X importtime`` writes a line as each
    module finishes importing, and the notice comes before any numpy or numba line."""
    import meshseq_format as ms
    from meshseq.demo import demo_sequence

    frames = tmp_path / "frames"
    frames.mkdir()
    for t in range(3):
        (frames / f"f{t}.obj").write_text(f"v 0 0 {t}\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    ms.write(tmp_path / "in.msq", demo_sequence(frames=2, resolution=6))
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environment["XDG_CACHE_HOME"] = str(tmp_path / "empty-cache")
    argv = [arg.format(frames=frames, tmp=tmp_path) for arg in command]
    child = subprocess.Popen([sys.executable, "-X", "importtime", "-m", "meshseq", *argv],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=environment,
                             cwd=PROJECT_ROOT)
    lines = []
    try:
        for line in child.stderr:
            lines.append(line)
            if line.startswith("import time:") and line.rstrip().endswith(("| numba", "| numpy")):
                break
    finally:
        child.kill()
        child.wait()
    notice = [i for i, line in enumerate(lines) if line.startswith("meshseq: compiling the codec kernels")]
    heavy = [i for i, line in enumerate(lines) if line.startswith("import time:") and ("numpy" in line or
                                                                                     "numba" in line)]
    assert notice and heavy and notice[0] < heavy[0], lines[-5:]
