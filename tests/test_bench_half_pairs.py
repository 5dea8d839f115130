"""benchmarks/half_pairs.py: the half-list density is the shipped density (so its time is
that of the same work), each pair of a block's own particles is visited once, and the
quick run writes its table."""
from __future__ import annotations

import json

import numpy as np
import pytest

from _bench import bench_modules
from sphsolid.kernels import CUBIC
from sphsolid.neighbors import CellList
from sphsolid.neighbors.cell_list import row_blocks
from sphsolid.physics.density import NUMBER_DENSITY, _density_rows


@pytest.mark.parametrize("K", [1, 2, 3, 7])
def test_half_lists_give_the_shipped_density_with_each_inner_pair_once(K):
    (HP,) = bench_modules("half_pairs")
    rng = np.random.default_rng(7)
    H, nb, n = 0.05, 150, 900
    x = rng.uniform(0.0, 0.4, size=(n, 3))
    mass = rng.uniform(0.5, 2.0, n)
    rest = rng.uniform(900.0, 1100.0, n)
    vol = rng.uniform(0.5e-6, 1.5e-6, n)
    start, index = CellList(np.zeros(3), np.full(3, 0.4), H).build(x, nb)
    start, index = start.copy(), index.copy()
    m = n - nb
    ra, va = np.zeros(n), vol.copy()
    _density_rows(NUMBER_DENSITY, CUBIC, H, nb, x, mass, rest, va, start, index,
                  row_blocks(start), ra)
    blocks = row_blocks(start, K)
    ostart, hstart = np.zeros(m + 1, np.int64), np.zeros(m + 1, np.int64)
    oidx, hidx = np.empty(len(index), np.int32), np.empty(len(index), np.int32)
    no, nh = HP.split_lists(nb, start, index, blocks, ostart, oidx, hstart, hidx)
    # every entry of the full lists is walked once, but an inner pair's two entries once
    # for both (and each particle's own entry once)
    assert no + 2 * nh - m == len(index)
    assert (K == 1) == (no == int(np.sum(index < nb)))
    rb, vb = np.zeros(n), vol.copy()
    HP.half_density(CUBIC, H, nb, x, mass, rest, vb, ostart, oidx[:no], hstart, hidx[:nh],
                    blocks, np.zeros(n), rb)
    np.testing.assert_allclose(rb[nb:], ra[nb:], rtol=1e-13)
    np.testing.assert_allclose(vb[nb:], va[nb:], rtol=1e-13)


def test_quick_run_writes_its_table(tmp_path):
    (HP,) = bench_modules("half_pairs")
    assert HP.main(["--quick", "--scenes", "duck_sink", "--threads", "1", "--blocks", "2",
                    "--repeats", "2", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "half_pairs_quick.json").read_text())
    (row,) = res["scenes"]["duck_sink"]["rows"]
    assert row["full_ms"] > 0 and row["half_ms"] > 0 and row["max_rel_diff"] < 1e-12
    assert 0.5 < row["walked_share"] < 1.0
    assert "duck_sink" in (tmp_path / "half_pairs_quick.md").read_text()
