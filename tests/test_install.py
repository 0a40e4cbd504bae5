"""The README's two set-up lines, in order, in one fresh virtual environment, leave a
working ``meshseq`` command (once, a numba cache left in site-packages turned the
package into an empty namespace that shadowed the editable install).  Slow: it
installs twice and compiles the kernels from a cold cache (8 minutes on a loaded
machine), so it runs in CI (``CI=true``, as ``.ci/run`` runs the suite) or when
``MESHSEQ_INSTALL_TEST=1`` asks for it, and says so when it skips."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys

import pytest

from meshseq_format import SPEC_VERSION

from .conftest import PROJECT_ROOT

pytestmark = pytest.mark.skipif(
    os.environ.get("CI", "").lower() != "true" and os.environ.get("MESHSEQ_INSTALL_TEST") != "1",
    reason="the install test runs under CI=true or MESHSEQ_INSTALL_TEST=1 (two installs and a cold compile)")


def readme_setup_lines() -> tuple[str, str]:
    """The first ``sh`` block's two commands; of the second, its pip install only (its
    npm ci and pytest are what the suite itself is)."""
    block = re.search(r"```sh\n(.*?)```", (PROJECT_ROOT / "README.md").read_text(encoding="utf-8"), re.S)
    first, second = [line.split("#")[0].strip() for line in block.group(1).splitlines()[:2]]
    pip = [part.strip() for part in second.split("&&") if " pip install " in part]
    assert first.startswith("python3 -m pip install . ") and len(pip) == 1
    return first, pip[0]


def test_readme_setup_lines_in_one_venv(tmp_path):
    source = tmp_path / "meshseq"
    shutil.copytree(PROJECT_ROOT, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", ".ci-venv", "node_modules", "build", "*.egg-info", "__pycache__"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH", "VIRTUAL_ENV")}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env['PATH']}", VIRTUAL_ENV=str(venv),
               XDG_CACHE_HOME=str(tmp_path / "cache"))

    def shell(command: str) -> subprocess.CompletedProcess:
        done = subprocess.run(["bash", "-c", command], cwd=source, env=env, capture_output=True, text=True,
                              timeout=1800)
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        return done

    first, second = readme_setup_lines()
    demo = shell(first)
    assert "bpvf" in demo.stdout
    site = next((venv / "lib").glob("python3*/site-packages"))
    assert not [p for p in site.rglob("*") if p.suffix in (".nbi", ".nbc")], "numba cache in site-packages"
    shell(second)
    version = shell("meshseq --version")
    assert version.stdout.startswith("meshseq ") and f"format {SPEC_VERSION}" in version.stdout
    where = shell("python3 -c 'import meshseq_format, meshseq_converters; "
                  "print(meshseq_format.__file__); print(meshseq_converters.__file__)'").stdout.split()
    assert where == [str(source / "meshseq_format" / "__init__.py"), str(source / "converters" / "__init__.py")]
