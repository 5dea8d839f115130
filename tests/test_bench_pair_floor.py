"""benchmarks/pair_floor.py: the gather-only twins load what they claim (each row's sum of
the named fields of its neighbours), so their times are those of real loads."""
from __future__ import annotations

import numpy as np
import pytest

from _bench import bench_modules


def test_twins_sum_the_fields_of_each_rows_neighbours():
    (PF,) = bench_modules("pair_floor")
    rng = np.random.default_rng(1)
    n, rows = 50, 20
    x, v = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    mass, rho, vol, p = (rng.uniform(1, 2, n) for _ in range(4))
    counts = rng.integers(0, 9, rows)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    index = rng.integers(0, n, start[-1]).astype(np.int32)
    out = np.empty(rows)
    rowsum = lambda f: np.array([f(index[start[q]:start[q + 1]]).sum() for q in range(rows)])  # noqa: E731
    from sphsolid.neighbors.cell_list import row_blocks

    for blocks in (row_blocks(start, 1), row_blocks(start, 3)):  # every row, once
        out[:] = np.nan
        PF.twin_filter(x, start, index, blocks, out)
        assert np.allclose(out, rowsum(lambda j: x[j].sum(axis=1)), rtol=1e-12, atol=1e-12)
        PF.twin_density(x, vol, start, index, blocks, out)
        assert np.allclose(out, rowsum(lambda j: x[j].sum(axis=1) + vol[j]),
                           rtol=1e-12, atol=1e-12)
        PF.twin_density_standard(x, vol, mass, start, index, blocks, out)
        assert np.allclose(out, rowsum(lambda j: x[j].sum(axis=1) + vol[j] + mass[j]),
                           rtol=1e-12, atol=1e-12)
        PF.twin_fused(x, v, mass, rho, vol, p, start, index, blocks, out)
        want = rowsum(lambda j: x[j].sum(axis=1) + v[j].sum(axis=1) + mass[j] + rho[j]
                      + vol[j] + p[j])
        assert np.allclose(out, want, rtol=1e-12, atol=1e-12)
    assert PF.GATHERS == {"filter": 3, "density": 4, "density_standard": 5, "fused": 10}


def test_quick_run_writes_its_table(tmp_path):
    import json

    (PF,) = bench_modules("pair_floor")
    assert PF.main(["--quick", "--scenes", "duck_sink", "--threads", "1", "--repeats", "2",
                    "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "pair_floor_quick.json").read_text())
    b = res["scenes"]["duck_sink"]["by_threads"]["1"]
    assert set(b["passes"]) == {"neighbors", "density", "pressure_and_artificial_viscosity"}
    for r in b["passes"].values():
        assert r["pairs_walked"] > 0 and r["measured_ms"] > 0 and r["twin_ms"] > 0
    assert b["steps_per_frame"] > 0 and np.isfinite(b["floor_s_per_frame"])
    assert "duck_sink" in (tmp_path / "pair_floor_quick.md").read_text()


def test_paper_table_takes_every_column_from_the_median_window():
    """``paper_table.median_window``: the row is one window's (the one with the median s per
    frame), not a median per column, which mixed windows (review, session 14: 12.32 ms per
    step from window 1 beside window 3's 221 steps and 2.59 s per frame)."""
    (PT,) = bench_modules("paper_table")
    w = [{"s_per_frame": s, "steps_per_frame": n, "ms_per_step": 1e3 * s / n,
          "us_per_particle_step": u, "s_per_pass": {"density": 3 * s / 2}}
         for s, n, u in ((2.45, 199.0, 0.54), (2.91, 221.0, 0.58), (2.59, 221.0, 0.51))]
    cols, passes = PT.median_window(w, 3)
    assert cols["window"] == 2 and cols["s_per_frame"] == 2.59
    assert cols["ms_per_step"] * cols["steps_per_frame"] == pytest.approx(1e3 * 2.59)
    assert cols["us_per_particle_step"] == 0.51 and passes == {"density": 2.59 / 2}
