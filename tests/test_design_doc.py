"""docs/design.md and the citations of it (fast, no msolve).

Checks that:
1. docs/design.md exists and its sections, headed ``## N. Title``, are numbered 1, 2, 3, ...
   consecutively;
2. every citation ``design.md section N`` (or ``sections N and M``, ``N, M``, ``N-M``) in the
   repository's *.py, *.md and *.toml files names a section that exists;
3. no file cites the old design note that lived outside the repository (``DESIGN.md`` in
   capitals): citations must name ``docs/design.md``.
"""
import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "design.md"
SKIP = {".venv", ".git", "__pycache__", "build", ".pytest_cache", ".hypothesis"}
CITATION = re.compile(r"design\.md,? sections? (\d+)((?:(?:, | and |-)\d+)*)", re.IGNORECASE)
OLD_NAME = re.compile(r"\bDESIGN\.md\b")


def sections() -> list[int]:
    """The numbers of the ``## N. Title`` headings, in order (fenced code blocks skipped)."""
    numbers, fenced = [], False
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif line.startswith("## ") and not fenced:
            m = re.fullmatch(r"## (\d+)\. \S.*", line)
            assert m, f"docs/design.md: heading not of the form '## N. Title': {line!r}"
            numbers.append(int(m[1]))
    return numbers


def source_files():
    """The repository's *.py, *.md, *.toml files (results/ only for its README)."""
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIP and not d.endswith(".egg-info")]
        for name in files:
            path = Path(folder, name)
            rel = path.relative_to(ROOT)
            if path.suffix in (".py", ".md", ".toml") and (
                    rel.parts[0] != "results" or rel == Path("results/README.md")):
                yield path, rel


def cited(m: re.Match) -> list[int]:
    """The section numbers of one citation ("3-5" is 3, 4, 5)."""
    numbers = [int(m[1])]
    for sep, n in re.findall(r"(, | and |-)(\d+)", m[2]):
        numbers += range(numbers[-1] + 1, int(n) + 1) if sep == "-" else [int(n)]
    return numbers


def test_sections_are_numbered_consecutively():
    assert DOC.is_file(), "docs/design.md is missing"
    numbers = sections()
    assert numbers == list(range(1, len(numbers) + 1)), numbers
    assert len(numbers) >= 10, "sections 1 to 10 keep the numbers that older citations use"


def test_every_citation_names_an_existing_section():
    existing = set(sections())
    bad = []
    for path, rel in source_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for m in CITATION.finditer(text):
            missing = [n for n in cited(m) if n not in existing]
            if missing:
                line = text.count("\n", 0, m.start()) + 1
                bad.append(f"{rel}:{line}: {m[0]!r} names missing section(s) {missing}")
    assert not bad, "\n".join(bad)


def test_no_file_cites_the_old_outside_note():
    this = Path(__file__).resolve().relative_to(ROOT)
    bad = []
    for path, rel in source_files():
        if rel in (this, DOC.relative_to(ROOT)):
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        bad += [f"{rel}:{text.count(chr(10), 0, m.start()) + 1}: {m[0]}"
                for m in OLD_NAME.finditer(text)]
    assert not bad, ("cite docs/design.md, not the old outside DESIGN.md:\n" + "\n".join(bad))
