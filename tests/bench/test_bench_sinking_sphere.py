"""benchmarks/sinking_sphere.py: the energy budget's machinery on a tiny case (R = 2 d,
d = 2 cm, 0.02 s): the kinetic energy closes on the passes' work with the step's mean
velocity to round-off, with v_n it misses by exactly the integrator's 1/2 dt^2 sum |F|^2/m,
and the rendered table holds every pass."""
from __future__ import annotations

import math

import numba
import pytest

from _bench import bench_modules

(sinking,) = bench_modules("sinking_sphere")


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def test_the_budget_closes_on_a_tiny_case():
    res = sinking.run(ratio=2.5, radius_d=2, d=0.02, ramp=0.01, end_time=0.02, fps=400.0,
                      progress=False)
    sm = sinking.summary(res)
    w = sm["w_gravity"]
    assert w > 0.0
    # stated tolerances: 1e-9 of gravity's work (round-off of ~100 steps of sums)
    assert abs(sm["closure_mean"]) < 1e-9 * w
    assert math.isclose(sm["closure_start"], sm["integrator"], rel_tol=1e-6, abs_tol=1e-9 * w)
    by = {b["pass"]: b for b in sm["budget"]}
    assert {"body_force", "pressure", "artificial_viscosity", "viscosity",
            "elastic_force"} <= set(by)
    # the dissipative passes remove energy; the sphere gains kinetic energy
    assert by["artificial_viscosity"]["removed"] > 0.0 and by["viscosity"]["removed"] > 0.0
    assert sm["delta"]["ke_sphere"] > 0.0
    # the sphere's budget: buoyancy is 1/ratio of gravity's work on it, opposite in sign
    assert math.isclose(sm["sphere"]["w_buoyancy"], -sm["sphere"]["w_gravity"] / 2.5)
    res["summary"] = sm
    res["argv"] = ["--quick"]
    res["machine"] = {"cpu_count": 2, "cpu_model": "x", "numba_threads": 1,
                      "numba_threading_layer": "default", "git": None, "started": "now",
                      "loadavg_start": [0.0], "loadavg_end": [0.0],
                      "versions": {"numba": "0", "numpy": "0", "python": "3", "sphsolid": "0"}}
    md = sinking.render(res)
    assert "| artificial_viscosity |" in md and "excess" in md
