"""Citations of the in-repository docs resolve: "notes §N" and "DESIGN.md §N".

Source comments cite ``docs/notes.md`` as "notes §1.2" (also "notes §1.1/§1.4",
"notes §2.1(a)", "notes §1.7a", "notes §1.3 "Sign quirk"") and ``docs/DESIGN.md`` as
"DESIGN.md §4" (also "DESIGN.md §4, §6.3"). Every cited section must exist there as a
heading or a labelled item, and a quoted label after a notes citation must occur in that
section. No file may point at documents outside the repository. Pure file reading.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTES = ROOT / "docs" / "notes.md"
DESIGN = ROOT / "docs" / "DESIGN.md"
CITING_DIRS = ("lyajax", "envs_jax", "experiments", "benchmarks", "tests", "docs")
CITING_FILES = ("README.md", "CHANGELOG.md")
SKIP_DIRS = {".venv", ".git", "__pycache__", "runs", "results", "lyajax.egg-info"}
TEXT_SUFFIXES = {".py", ".md", ".toml", ".sh", ".txt", ".cfg", ".yml", ".yaml", ".ini"}
# built by concatenation so that this file does not match itself
OUTSIDE_REFERENCES = ("../" + "shared", "shared/" + "DESIGN.md", "original_code" + "_notes.md")

_SECTION = r"§\d+(?:\.\d+)*(?:\([a-d]\)|[a-d](?![a-z]))?"
_LIST = rf"{_SECTION}(?:\s*(?:,|/|and|&)\s*{_SECTION})*"
NOTES_CITE = re.compile(rf"\bnotes\s+({_LIST})(?:\s+\"([^\"]+)\")?")
DESIGN_CITE = re.compile(rf"\bDESIGN\.md\s+({_LIST})")
HEADING = re.compile(r"^#+\s+(§[0-9.]+(?:\([a-d]\))?)\s", re.M)
LABEL = re.compile(r"^\s*[-*]\s+\*\*(§[0-9.]+(?:\([a-d]\))?)\s", re.M)


def _normalise(section: str) -> str:
    """``§1.7a`` -> ``§1.7(a)``; a trailing full stop of a sentence is not part of it."""
    section = section.rstrip(".")
    match = re.fullmatch(r"(§[0-9.]+?)\.?([a-d])", section)
    return f"{match.group(1)}({match.group(2)})" if match else section


def _sections(path: Path) -> dict[str, str]:
    """Section label -> its text (up to the next heading of any level)."""
    text = path.read_text(encoding="utf-8")
    labels = [(m.start(), m.group(1)) for m in HEADING.finditer(text)]
    starts = [m.start() for m in re.finditer(r"^#+\s", text, re.M)] + [len(text)]
    body = {}
    for start, label in labels:
        end = next(s for s in starts if s > start)
        body[label] = text[start:end]
    for m in LABEL.finditer(text):
        body.setdefault(m.group(1), text[m.start() : text.find("\n\n", m.start())])
    return body


def _citing_files() -> list[Path]:
    files = [ROOT / name for name in CITING_FILES if (ROOT / name).exists()]
    for top in CITING_DIRS:
        for path in sorted((ROOT / top).rglob("*")):
            rel = path.relative_to(ROOT)
            if path.suffix in {".py", ".md"} and not SKIP_DIRS & set(rel.parts):
                files.append(path)
    return [f for f in files if f not in (NOTES, DESIGN)]


def _citations(pattern: re.Pattern) -> list[tuple[str, str, str | None]]:
    """(``file:line``, section, quoted label or None) for every citation."""
    found = []
    for path in _citing_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for m in pattern.finditer(text):
            where = f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}"
            sections = re.findall(_SECTION, m.group(1))
            label = m.group(2) if pattern.groups > 1 else None
            for i, section in enumerate(sections):
                found.append((where, _normalise(section), label if i == 0 else None))
    return found


def _flat(text: str) -> str:
    return " ".join(text.replace("**", "").split()).lower()


def _missing(cites, sections: dict[str, str]) -> list[str]:
    missing = []
    for where, section, label in cites:
        # "§2.1" is satisfied by "§2.1"; "§6.3" by a labelled item "§6.3"
        if section not in sections:
            missing.append(f"{where}: {section} not in the doc")
        elif label and " ".join(label.split()).lower() not in _flat(sections[section]):
            missing.append(f'{where}: "{label}" not found in {section}')
    return missing


def test_docs_exist_with_their_citation_line():
    assert '"notes §N"' in NOTES.read_text(encoding="utf-8")[:1000]
    assert '"DESIGN.md §N"' in DESIGN.read_text(encoding="utf-8").splitlines()[0]


def test_notes_keep_the_numbering_the_code_relies_on():
    sections = _sections(NOTES)
    expected = ["§0", "§1", "§2", "§3", "§4", "§5", "§6"]
    expected += [f"§1.{i}" for i in range(13)] + [f"§2.{i}" for i in range(1, 17)]
    expected += [f"§2.1({c})" for c in "abcd"] + ["§1.7(a)", "§1.7(b)"]
    assert [s for s in expected if s not in sections] == []


def test_design_keeps_its_numbering():
    sections = _sections(DESIGN)
    expected = [f"§{i}" for i in range(1, 9)] + [f"§6.{i}" for i in range(1, 7)]
    assert [s for s in expected if s not in sections] == []


def test_every_notes_citation_resolves():
    cites = _citations(NOTES_CITE)
    assert len(cites) > 100, "the citation pattern no longer finds the code's citations"
    assert _missing(cites, _sections(NOTES)) == []


def test_every_design_citation_resolves():
    cites = _citations(DESIGN_CITE)
    assert len(cites) > 10, "the citation pattern no longer finds the code's citations"
    assert _missing(cites, _sections(DESIGN)) == []


@pytest.mark.parametrize(
    "text, expected",
    [
        ("notes §1.1/§1.4), which", ["§1.1", "§1.4"]),
        ("(notes §2.1(a)/§2.2). The", ["§2.1(a)", "§2.2"]),
        ("never uses, notes §1.7a). A_c", ["§1.7(a)"]),
        ("see notes §3.", ["§3"]),
        ("notes §1.0, §1.2 and §6", ["§1.0", "§1.2", "§6"]),
    ],
)
def test_citation_pattern(text, expected):
    m = NOTES_CITE.search(text)
    assert [_normalise(s) for s in re.findall(_SECTION, m.group(1))] == expected


def test_missing_section_is_reported():
    sections = {"§1.2": "### §1.2 LAC\n- finite horizon: sum\n"}
    cites = [("a.py:1", "§1.2", "finite horizon"), ("b.py:2", "§9.9", None)]
    assert _missing(cites, sections) == ["b.py:2: §9.9 not in the doc"]
    assert _missing([("c.py:3", "§1.2", "Sign quirk")], sections) == [
        'c.py:3: "Sign quirk" not found in §1.2'
    ]


def test_no_reference_to_documents_outside_the_repository():
    offenders = []
    for path in sorted(ROOT.rglob("*")):
        rel = path.relative_to(ROOT)
        if SKIP_DIRS & set(rel.parts) or path == Path(__file__).resolve():
            continue
        if not path.is_file() or (path.suffix not in TEXT_SUFFIXES and path.name != "Makefile"):
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        offenders += [f"{rel}: {ref}" for ref in OUTSIDE_REFERENCES if ref in text]
    assert offenders == []
