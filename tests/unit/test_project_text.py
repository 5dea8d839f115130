"""The project's text says what the code does and why, in the present tense: no comment,
docstring or page narrates its history (which work session found a fault, what a review
said, how things were before a fix). History lives in ``git log`` and, for what users
notice, in ``CHANGELOG.md``, which this test does not read.

Scanned: ``sphsolid/``, ``tests/``, ``benchmarks/``, ``docs/`` and ``README.md``; not the
committed measurements (``benchmarks/results/*.json``), images, binary files or caches.
"""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("sphsolid", "tests", "benchmarks", "docs", "README.md")
SKIPPED_DIRS = {"__pycache__", ".pytest_cache", ".hypothesis"}
SKIPPED_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".svg", ".webp", ".mp4", ".pdf",
                    ".npz", ".npy", ".vtu", ".ply", ".obj", ".stl", ".nbi", ".nbc", ".pyc"}

# Each pattern is built from pieces, so that this file's own source does not match it.
_S = "sess" + "ion"
HISTORY = [
    re.compile(p, re.IGNORECASE)
    for p in (
        r"\b" + _S + r" \d+",                       # a work session's number
        r"\b" + _S + r"s? \d+\s*[-\u2013]\s*\d+",   # a range of them
        r"\bfound in " + "rev" + r"iew\b",          # an inspection named as the finder
        r"\brev" + r"iew, ",                        # an inspection cited with its date
        r"\(rev" + r"iew\b",                        # an inspection cited in brackets
        r"\bbef" + r"ore \(",                       # the state ahead of a fix, told
        # a git hash as a point in time: hex digits with a letter and a digit
        r"\b(bef" + r"ore|since|until) (?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b",
    )
]


def scanned_files():
    for name in SCANNED:
        top = ROOT / name
        if top.is_file():
            yield top
            continue
        for path in sorted(top.rglob("*")):
            rel = path.relative_to(ROOT)
            if not path.is_file() or SKIPPED_DIRS.intersection(rel.parts) \
                    or any(part.startswith(".") for part in rel.parts):
                continue
            if path.suffix.lower() in SKIPPED_SUFFIXES:
                continue
            if rel.parts[:2] == ("benchmarks", "results") and path.suffix == ".json":
                continue
            if path.resolve() == Path(__file__).resolve():
                continue
            yield path


def read_text(path: Path) -> str | None:
    """The file's text, or None for a binary file."""
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def history_lines() -> list[str]:
    hits = []
    for path in scanned_files():
        text = read_text(path)
        if text is None:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if any(p.search(line) for p in HISTORY):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    return hits


def test_the_patterns_match_history_and_not_reasons():
    history = ["(found in review, session 14: exit 6)", "measured in Session 9",
               "sessions 12-14", "Before (the fix), X happened", "(review)",
               "a second Ctrl-C (review, s. 14)", "Before " + "fd092c1 it started"]
    reasons = ["measured: 0.49 m/s, fluid 2.3%", "start_new_session=True",
               "before decade 1 ends", "since 1e-9 d is far below", "until 1000000 steps",
               "the review of a scene", "before the first frame", "a session of its own"]
    assert all(any(p.search(s) for p in HISTORY) for s in history)
    assert not any(p.search(s) for p in HISTORY for s in reasons)


def test_no_text_narrates_history():
    """Each hit as ``path:line: text``; rewrite it as the present-tense reason, and move
    what happened to the commit message (or ``CHANGELOG.md`` where users notice it)."""
    hits = history_lines()
    assert not hits, (f"{len(hits)} lines narrate history:\n" + "\n".join(hits))
