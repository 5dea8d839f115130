"""benchmarks/estimate.py: one case measures the estimate and the run it estimates, and
the table renders every case."""
from __future__ import annotations

import math

import numba
import pytest

from _bench import bench_modules

(estimate,) = bench_modules("estimate")


@pytest.fixture(autouse=True)
def keep_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_one_case_times_the_estimate_and_the_run():
    r = estimate.one("dam_break", ["simulation.end_time=0.01",
                                   "simulation.particle_spacing=0.04"], threads=1)
    assert r["estimate_s"] > 0.0 and r["real_s"] > 0.0
    assert math.isclose(r["ratio"], r["estimate_s"] / r["real_s"])
    # the steps at the first time step against the steps run: the dam break at rest at first
    assert 0.5 < r["steps_estimated"] / r["steps_real"] < 2.0
    res = {"threads": 1, "repeats": 1, "cases": {"dam_break": [r]},
           "machine": {"cpu_count": 2, "cpu_model": "x", "numba_threads": 1,
                       "numba_threading_layer": "default", "git": None, "started": "now",
                       "loadavg_start": [0.0], "loadavg_end": [0.0],
                       "versions": {"numba": "0", "numpy": "0", "python": "3",
                                    "sphsolid": "0"}}}
    md = estimate.render(res)
    assert "| dam_break |" in md and "estimate / real" in md
