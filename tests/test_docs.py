"""The library, the docs and the README cite only what a reader of the repository can open.

No "SPEC" citations (a design file that is not part of the repository) and no paths into
``../shared`` (outside the repository); every ``docs/<file>.md sec. N`` or
``docs/<file>.md, "Heading"`` reference names a docs file and a section it has.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: What is scanned: the library, the optimiser, the docs, the README and the studies.
SCANNED = ["diffveh", "optimise", "docs", "studies", "README.md"]
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".rst", ".cfg", ".ini", ".json", ".yaml", ".yml"}
THIS_FILE = Path(__file__).resolve()

# "SPEC" as a word: SPEC sec. 3, SPEC's, SPEC.md; not identifiers such as _SPECIAL
SPEC = re.compile(r"\bSPEC\b")
SHARED = re.compile(r"\.\./shared|\.\.\\shared")
SECTION_REF = re.compile(r"docs/(\w+)\.md,?\s+sec(?:tion|tions|s|\.)?\.?\s+(\d+[a-z]?)\b")
HEADING_REF = re.compile(r"docs/(\w+)\.md,\s+\"([^\"\n]+)\"")


def _files():
    for name in SCANNED:
        path = ROOT / name
        if path.is_file():
            yield path
            continue
        for f in sorted(path.rglob("*")):
            if f.is_file() and f.suffix in TEXT_SUFFIXES and "__pycache__" not in f.parts:
                if f.resolve() != THIS_FILE:
                    yield f


FILES = list(_files())


def _hits(pattern):
    hits = []
    for f in FILES:
        for k, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{f.relative_to(ROOT)}:{k}: {line.strip()}")
    return hits


def _headings(doc: str) -> list[str]:
    text = (ROOT / "docs" / f"{doc}.md").read_text(encoding="utf-8")
    return [m.group(1).strip() for m in re.finditer(r"^#+\s+(.+)$", text, re.M)]


def test_the_scan_covers_the_library_docs_and_readme():
    names = {f.relative_to(ROOT).as_posix() for f in FILES}
    assert {"README.md", "docs/physics.md", "diffveh/model/tire.py"} <= names
    assert "tests/test_docs.py" not in names


def test_the_scan_finds_a_spec_citation_and_a_shared_path():
    # the patterns themselves: what they must catch and what they must leave alone
    for text in ("(SPEC sec. 10)", "the SPEC's form", "see SPEC.md"):
        assert SPEC.search(text), text
    assert not SPEC.search("_SPECIAL = (...)") and not SPEC.search("spec_of(P, 'mass')")
    assert SHARED.search("../shared/SPEC.md") and not SHARED.search("n_shared=1")


def test_no_spec_citations():
    hits = _hits(SPEC)
    assert not hits, "cite docs/*.md instead of SPEC:\n" + "\n".join(hits)


def test_no_paths_into_shared():
    hits = _hits(SHARED)
    assert not hits, "../shared is outside the repository:\n" + "\n".join(hits)


def _refs(pattern):
    refs = set()
    for f in FILES:
        for m in pattern.finditer(f.read_text(encoding="utf-8")):
            refs.add((f.relative_to(ROOT).as_posix(), m.group(1), m.group(2)))
    return sorted(refs)


@pytest.mark.parametrize("where, doc, section", _refs(SECTION_REF))
def test_numbered_section_references_resolve(where, doc, section):
    assert (ROOT / "docs" / f"{doc}.md").is_file(), f"{where}: no docs/{doc}.md"
    numbers = {h.split(".", 1)[0] for h in _headings(doc) if re.match(r"\d+[a-z]?\.", h)}
    assert section in numbers, f"{where}: docs/{doc}.md has no section {section}"


@pytest.mark.parametrize("where, doc, heading", _refs(HEADING_REF))
def test_named_section_references_resolve(where, doc, heading):
    assert (ROOT / "docs" / f"{doc}.md").is_file(), f"{where}: no docs/{doc}.md"
    headings = [h.lower() for h in _headings(doc)]
    assert any(h.startswith(heading.lower()) for h in headings), (
        f'{where}: docs/{doc}.md has no section "{heading}"'
    )
