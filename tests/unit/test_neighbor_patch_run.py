"""A run that patches its neighbour lists (``simulation.neighbor_patch`` > 0) is the
run that searches the cells whenever a particle passes skin / 2 (``neighbor_patch = 0``):
the lists hold the same pairs, in another order, so the results agree to round-off.
The lists themselves: ``tests/unit/test_neighbors.py`` (against the brute-force oracle)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_cell_order import by_id, scene_file, simulate  # noqa: E402


def test_patched_lists_give_the_searching_run(tmp_path):
    frames = 6  # the jet reaches the block and spreads; round-off has not grown yet
    base = scene_file(tmp_path, True).read_text()
    runs = []
    for share in (0.3, 0.0):  # the jet is a third of the particles and all of it is fast
        p = tmp_path / f"patch_{share}.toml"
        p.write_text(base.replace("cell_order = true",
                                  f"cell_order = true\nneighbor_patch = {share}"), "utf-8")
        runs.append(simulate(p, frames))
    patched, searching = runs
    assert patched.cells.patches > 100  # it patched, often (measured 183, 26 searches)
    assert searching.cells.patches == 0
    assert searching.cells.searches > patched.cells.searches
    assert patched.steps == searching.steps
    dx = np.abs(by_id(patched, "x") - by_id(searching, "x")).max()
    assert dx < 1e-9, dx  # measured 4.6e-16 m
    print(f"patches {patched.cells.patches}, searches {patched.cells.searches} vs "
          f"{searching.cells.searches}; largest position difference {dx:.2e} m")
