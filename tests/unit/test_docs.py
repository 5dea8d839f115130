"""The generated pages of ``docs/`` are those their commands make now, and every citation
of a page in the code, tests and benchmarks names a page and a heading that exist."""
from __future__ import annotations

import re
from pathlib import Path

from sphsolid.cli import keys_markdown

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_scene_keys_page_is_up_to_date():
    """docs/scenes.md is ``sphsolid keys --markdown``: remake it after a schema change."""
    assert (DOCS / "scenes.md").read_text(encoding="utf-8") == keys_markdown(), (
        "docs/scenes.md is out of date: run sphsolid keys --markdown > docs/scenes.md")


def test_scene_keys_page_lists_every_key():
    from sphsolid.scene import iter_keys

    text = (DOCS / "scenes.md").read_text(encoding="utf-8")
    for key, *_ in iter_keys():
        assert f"| `{key.rpartition('.')[2]}` |" in text, key


# --------------------------------------------------------------------------- citations
ROOT = DOCS.parent
CITING = ("sphsolid", "tests", "benchmarks")
# "docs/<page>.md (<Section>)" or "(<Section>; <Section>)"; the pieces keep this file's
# own source from matching the bare form below
CITATION = re.compile(r"docs/([\w-]+\.md)\s*\(([^()]*)\)")
BARE = re.compile(r"physics\.md" + r"\s*\u00a7")


def cited_files():
    for top in CITING:
        for path in sorted((ROOT / top).rglob("*")):
            if path.suffix in (".py", ".md", ".toml", ".txt") and path.is_file() \
                    and "__pycache__" not in path.parts:
                yield path


def headings(page: Path) -> set[str]:
    return {m.group(1).strip() for m in
            re.finditer(r"^#{1,6}\s+(.+?)\s*$", page.read_text(encoding="utf-8"), re.M)}


def test_citations_name_an_existing_page_and_heading():
    """Every "docs/<page>.md (<Section>)" in the code, tests and benchmarks names a page of
    docs/ and a heading of that page (several headings: separated by "; ")."""
    bad, seen = [], 0
    for path in cited_files():
        text = path.read_text(encoding="utf-8")
        for m in CITATION.finditer(text):
            page = DOCS / m.group(1)
            line = text.count("\n", 0, m.start()) + 1
            where = f"{path.relative_to(ROOT)}:{line}"
            if not page.is_file():
                bad.append(f"{where}: no page docs/{m.group(1)}")
                continue
            known = headings(page)
            for section in m.group(2).split(";"):
                section = " ".join(section.split())
                seen += 1
                if section not in known:
                    bad.append(f"{where}: docs/{m.group(1)} has no heading {section!r}")
    assert seen > 40, seen  # the pattern still finds the citations
    assert not bad, "\n".join(bad)


def test_no_text_cites_the_reference_s_section_numbers():
    """Section numbers of a physics reference outside the repository mean nothing to a
    reader of a clone: cite docs/physics.md or docs/validation.md by heading instead."""
    hits = []
    for top in (*CITING, "docs"):
        for path in sorted((ROOT / top).rglob("*")):
            if path.is_file() and path.suffix in (".py", ".md", ".toml", ".txt"):
                for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                    if BARE.search(line):
                        hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_validation_page_is_linked():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "(docs/validation.md)" in readme
    assert "(validation.md)" in (DOCS / "physics.md").read_text(encoding="utf-8")
