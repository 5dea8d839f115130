"""A sphere released in still water (benchmarks/added_mass.py): its acceleration over the
first R/2 of travel against potential flow's (r - 1)/(r + 1/2) g (docs/validation.md
(Added mass by formulation)). With the transport-velocity formulation in a box the water
fills (no free surface), R = 6 d: within 10% at density ratios 1.5, 2.5, 5 and 10. Slow:
about a minute each."""
from __future__ import annotations

import numba
import pytest

from _bench import bench_modules

(am,) = bench_modules("added_mass")

pytestmark = pytest.mark.slow


@pytest.fixture(autouse=True)
def two_threads():
    n = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    yield
    numba.set_num_threads(n)


@pytest.mark.parametrize("ratio", [1.5, 2.5, 5.0, 10.0])
def test_added_mass_with_the_transport_velocity(ratio):
    r = am.release(ratio=ratio, radius_d=6, filled=True, transport=True)
    print(f"ratio {ratio}: a/g {r['a_over_g']:.3f}, potential flow {r['a_over_g_pf']:.3f}, "
          f"error {100 * r['error']:+.1f}% ({r['samples_in_fit']} samples)")
    assert r["samples_in_fit"] >= 8
    assert abs(r["error"]) < 0.10
