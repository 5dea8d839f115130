"""benchmarks/paper_table.py: the table's row comes from one timed window."""
from __future__ import annotations

import pytest

from _bench import bench_modules


def test_paper_table_takes_every_column_from_the_median_window():
    """``paper_table.median_window``: the row is one window's (the one with the median s per
    frame), not a median per column, which would put one window's ms per step beside
    another's steps per frame."""
    (PT,) = bench_modules("paper_table")
    w = [{"s_per_frame": s, "steps_per_frame": n, "ms_per_step": 1e3 * s / n,
          "us_per_particle_step": u, "s_per_pass": {"density": 3 * s / 2}}
         for s, n, u in ((2.45, 199.0, 0.54), (2.91, 221.0, 0.58), (2.59, 221.0, 0.51))]
    cols, passes = PT.median_window(w, 3)
    assert cols["window"] == 2 and cols["s_per_frame"] == 2.59
    assert cols["ms_per_step"] * cols["steps_per_frame"] == pytest.approx(1e3 * 2.59)
    assert cols["us_per_particle_step"] == 0.51 and passes == {"density": 2.59 / 2}
