"""The docs hold together: every relative link of the Markdown files resolves (file and heading),
every `docs/NAME.md` that code or docs name exists, and no file cites a design note that lives
outside the repository (the repository's own docs/architecture.md and docs/algorithm.md are the
references)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SKIP_DIRS = {
    ".git", ".venv", ".esaco-cache", "__pycache__", "build", "node_modules", "bench-results",
    ".pytest_cache", ".hypothesis", ".ruff_cache", ".benchmarks",
}  # fmt: skip
TEXT_SUFFIXES = {".md", ".py", ".toml", ".sh", ".c", ".h", ".ino", ".tcss", ".cfg", ".txt"}

LINK = re.compile(r"!?\[[^\]]*\]\(([^()\s]+)(?:\s+\"[^\"]*\")?\)")
DOC_NAME = re.compile(r"(?<![\w/.-])docs/[\w./-]+?\.md\b")
# Whole words, case-sensitive, as `git grep -w` finds them; spelled in two parts so that this
# file does not find itself.
OUTSIDE_NOTES = re.compile(
    r"\b(?:" + "DES" + r"IGN|" + "STY" + r"LE)\b|\.\./shared\b|\bshared/reference\b"
)


def files(root: Path, suffixes: set[str]) -> list[Path]:
    """Every file under root with one of the suffixes (and the extensionless CI scripts)."""
    out = []
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if any(part in SKIP_DIRS for part in rel.parts) or not p.is_file():
            continue
        if p.suffix in suffixes or p.name == "Makefile" or rel.parts[0] == ".ci":
            out.append(p)
    return out


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"`([^`]*)`", r"\1", heading.strip()).lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def prose_lines(text: str, strip_code: bool = True) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, inline code spans removed (or kept)."""
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, re.sub(r"`[^`]*`", "", line) if strip_code else line))
    return out


def anchors(md: Path) -> set[str]:
    seen: dict[str, int] = {}
    for _, line in prose_lines(md.read_text(encoding="utf-8"), strip_code=False):
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            base = slug(m.group(1))
            k = seen.get(base, 0)
            seen[base] = k + 1
            seen.setdefault(base if k == 0 else f"{base}-{k}", 1)
    return set(seen)


def dead_links(root: Path) -> list[str]:
    """Every relative link of every Markdown file under root that does not resolve."""
    dead = []
    for md in files(root, {".md"}):
        for n, line in prose_lines(md.read_text(encoding="utf-8")):
            for target in LINK.findall(line):
                if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
                    continue
                path, _, anchor = target.partition("#")
                dest = (md.parent / path).resolve() if path else md
                where = f"{md.relative_to(root)}:{n}: {target}"
                if not dest.exists():
                    dead.append(f"{where}: no such file")
                elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                    dead.append(f"{where}: no heading #{anchor}")
    return dead


def test_every_relative_link_of_readme_and_docs_resolves():
    assert dead_links(ROOT) == []


def test_every_docs_page_that_code_or_docs_name_exists():
    missing = []
    for f in files(ROOT, TEXT_SUFFIXES):
        if f == Path(__file__).resolve():  # its own examples
            continue
        text = f.read_text(encoding="utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            for name in DOC_NAME.findall(line):
                if not (ROOT / name).exists():
                    missing.append(f"{f.relative_to(ROOT)}:{n}: {name}")
    assert missing == []


def test_no_file_cites_a_design_note_outside_the_repository():
    cited = []
    for f in files(ROOT, TEXT_SUFFIXES):
        text = f.read_text(encoding="utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            if OUTSIDE_NOTES.search(line):
                cited.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert cited == []


def test_the_checker_finds_a_dead_link_a_missing_heading_and_a_citation(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# A page\n\n## Its `part`\n")
    (tmp_path / "README.md").write_text(
        "[ok](docs/a.md) [ok](docs/a.md#its-part) [web](https://example.org/x.md)\n"
        "```\n[in code](docs/none.md)\n```\n"
        "[dead](docs/none.md) [bad anchor](docs/a.md#nowhere)\n"
    )
    assert dead_links(tmp_path) == [
        "README.md:5: docs/none.md: no such file",
        "README.md:5: docs/a.md#nowhere: no heading #nowhere",
    ]
    assert OUTSIDE_NOTES.search("see " + "DES" + "IGN section 2")
    assert OUTSIDE_NOTES.search("(" + "STY" + "LE: the OMPL habit)")
    assert not OUTSIDE_NOTES.search("a design note; the style guide")
