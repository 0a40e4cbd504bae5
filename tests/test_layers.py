"""The layer rule of CONTRIBUTING.md, read from the source (every import statement,
also those inside functions): the format imports nothing of the project above it,
the converters only the format, the conformance suite only the format (its reference
decoder nothing at all), and the applications anything below them.  No module
imports ``converters`` or ``conformance`` by their folder names, which would load a
second copy beside the installed ``meshseq_converters`` / ``meshseq_conformance``."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from .conftest import PROJECT_ROOT

# folder -> installed import name
PACKAGES = {"meshseq_format": "meshseq_format", "converters": "meshseq_converters",
            "conformance": "meshseq_conformance", "meshseq": "meshseq"}
PROJECT_NAMES = set(PACKAGES.values())
ALLOWED = {
    "meshseq_format": set(),
    "meshseq_converters": {"meshseq_format"},
    "meshseq_conformance": {"meshseq_format", "meshseq_conformance.reference"},
    "meshseq_conformance.reference": set(),
    "meshseq": {"meshseq_format", "meshseq_converters", "meshseq_conformance", "meshseq_conformance.reference"},
}


def imported_modules(path: Path, package: str) -> set[str]:
    """Absolute names of every module ``path`` (a module of ``package``) imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[:len(parts) - node.level + 1]
                if node.module:
                    names.add(".".join(base + [node.module]))
                else:
                    names.update(".".join(base + [alias.name]) for alias in node.names)
            else:
                names.add(node.module)
    return names


def module_package(path: Path) -> str:
    """The import name of the package a source file belongs to."""
    relative = path.relative_to(PROJECT_ROOT)
    return ".".join([PACKAGES[relative.parts[0]], *relative.parts[1:-1]])


def layer(package: str) -> str:
    return max((name for name in ALLOWED if package == name or package.startswith(name + ".")), key=len)


SOURCES = sorted(p for folder in PACKAGES for p in (PROJECT_ROOT / folder).rglob("*.py"))


def test_every_package_has_sources():
    assert {p.relative_to(PROJECT_ROOT).parts[0] for p in SOURCES} == set(PACKAGES)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PROJECT_ROOT)))
def test_imports_follow_the_layers(path):
    package = module_package(path)
    own = layer(package)
    allowed = ALLOWED[own] | {own}
    wrong = sorted(name for name in imported_modules(path, package)
                   if name.split(".")[0] in PROJECT_NAMES and layer(name) not in allowed)
    assert not wrong, f"{package} ({own}) may import {sorted(allowed)} only"


@pytest.mark.parametrize("path", SOURCES + sorted(p for folder in ("tests", "bench")
                                                  for p in (PROJECT_ROOT / folder).rglob("*.py")),
                         ids=lambda p: str(p.relative_to(PROJECT_ROOT)))
def test_no_import_by_folder_name(path):
    top = path.relative_to(PROJECT_ROOT).parts[0]
    names = imported_modules(path, module_package(path) if top in PACKAGES else top)
    assert not {n for n in names if n.split(".")[0] in ("converters", "conformance")}


def test_the_checker_sees_imports_inside_functions(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("def f():\n    from meshseq_converters import gltf\n    from . import decoder\n"
                      "    import meshseq.cli\n")
    assert imported_modules(source, "meshseq_format") == {"meshseq_converters", "meshseq_format.decoder",
                                                          "meshseq.cli"}
    assert layer("meshseq_conformance.reference.geometry") == "meshseq_conformance.reference"
