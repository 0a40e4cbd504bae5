"""Shared test fixtures.

Real data lives in ``../shared/data`` (relative to the project root) and is never
copied into the project.  Where it is absent, tests that need it skip with the reason;
under CI (``CI=true``) a missing data folder is an error instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = PROJECT_ROOT.parent / "shared" / "data"


def shared_path(relative: str) -> Path:
    """Path of ``relative`` inside ../shared/data; skip (or fail under CI) when missing."""
    path = SHARED_DATA / relative
    if not path.exists():
        message = f"shared test data {relative!r} not found at ../shared/data"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message + " (CI=true: missing data is an error)")
        pytest.skip(message)
    return path


@pytest.fixture
def shared():
    return shared_path


def node_package(name: str) -> Path:
    """Folder of the npm package ``name`` installed by ``npm ci`` at the project root.

    Skips when node or the package is missing (``npm ci`` not run); under CI that is
    an error, since ``.ci/run`` installs them.
    """
    import shutil

    folder = PROJECT_ROOT / "node_modules" / name
    if shutil.which("node") is None or not folder.is_dir():
        message = f"node or npm package {name!r} missing (run `npm ci` at the project root)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message + " (CI=true: .ci/run installs it)")
        pytest.skip(message)
    return folder


def python_module(name: str, what: str):
    """Import the optional module ``name`` (``what`` says how to get it); skip the
    calling test module when it is missing, except under CI, which installs it."""
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError:
        message = f"{what} is not installed"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message + " (CI=true: .ci/run installs it)", pytrace=False)
        pytest.skip(message, allow_module_level=True)


@pytest.fixture(autouse=True)
def quiet_stages(monkeypatch):
    """In-process command-line runs print no "STAGE ..." line however slow the shared
    machine makes a stage (tests compare stderr exactly); ``tests/test_cli_shell.py``
    checks the lines themselves with the threshold at 0."""
    import meshseq.cli

    monkeypatch.setattr(meshseq.cli, "STAGE_NOTICE_S", 1e6)
