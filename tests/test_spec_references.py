"""References to the spec in the code and the documents name sections that exist: every
"section N.M" (and "sections N and M") outside the spec is one of the spec's numbered
headings, and nothing cites the deleted draft."""

from __future__ import annotations

import re

from .conftest import PROJECT_ROOT

SPEC = PROJECT_ROOT / "spec" / "meshseq.md"
NUMBER = r"\d+(?:\.\d+)*"
CITATION = re.compile(rf"\b[Ss]ections? ({NUMBER}(?:(?:, | and | or | to ){NUMBER})*)")
OTHER_SPECS = re.compile(r"(glTF|GLB|KHR|ECMA|RFC|IEEE|USD)[^\n]{0,24}\Z")


def headings() -> set[str]:
    return set(re.findall(rf"^#+ ({NUMBER})\.? ", SPEC.read_text(encoding="utf-8"), re.M))


def sources():
    folders = ("meshseq_format", "converters", "conformance", "meshseq", "tests", "bench", "spec/extensions")
    for folder in folders:
        for path in sorted((PROJECT_ROOT / folder).rglob("*")):
            if path.suffix in (".py", ".md") and "node_modules" not in path.parts:
                yield path
    yield from (PROJECT_ROOT / name for name in ("README.md", "CONTRIBUTING.md"))


def citations(text: str) -> list[tuple[int, str]]:
    """(line, section number) of each citation of the meshseq spec in ``text``."""
    found = []
    for match in CITATION.finditer(text):
        if OTHER_SPECS.search(text[max(0, match.start() - 40):match.start()]):
            continue
        line = text.count("\n", 0, match.start()) + 1
        found.extend((line, number) for number in re.findall(NUMBER, match.group(1)))
    return found


def test_every_cited_section_exists():
    known = headings()
    assert {"5.3.1", "8.2", "12", "14.1"} <= known
    wrong = [f"{path.relative_to(PROJECT_ROOT)}:{line}: section {number}"
             for path in sources() for line, number in citations(path.read_text(encoding="utf-8"))
             if number not in known]
    assert not wrong, "\n".join(wrong)


def test_nothing_cites_the_draft():
    assert not [path for path in sources() if "spec/draft" in path.read_text(encoding="utf-8")
                and path != PROJECT_ROOT / "tests" / "test_spec_references.py"]


def test_the_checker_reads_lists_and_skips_other_specs():
    text = "see section 5.2 and 8.3\nglTF 2.0 section 3.11 here\nsections 9, 10 or 99"
    assert citations(text) == [(1, "5.2"), (1, "8.3"), (3, "9"), (3, "10"), (3, "99")]
