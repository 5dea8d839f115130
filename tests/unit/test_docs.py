"""The generated pages of ``docs/`` are those their commands make now."""
from __future__ import annotations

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
