"""The curvature study of benchmarks/accuracy_cost.py (``accuracy_cases.run_curvature``):
a static drop relaxed from its lattice, then each model's curvature on its particles.

Its quick cases (R/d = 5, 0.1 s of relaxation, a few seconds each) must already show what
the slow validation test (tests/physics/test_validation_surface_tension.py, R/d = 6 and 10) shows:
the paper's curvature is near 1/r on every surface particle, the classic colour-field
model's is several times too large. Measured at git aa9cf5e+: paper mean kappa r / 2 =
1.068, Mueller 3.119; the paper's Young-Laplace jump +5.1%."""
from __future__ import annotations

import math

import pytest

from _bench import BENCH, bench_modules


@pytest.mark.slow  # about a minute on 2 cores with a cold Numba cache (the surface-tension kernels)
def test_quick_curvature_cases_measure_the_paper_model_near_one_over_r():
    (A,) = bench_modules("accuracy_cases")
    cases = [c for c in A.build_cases(quick=True) if c["study"] == "curvature"]
    assert [c["label"] for c in cases] == ["shipped defaults", "surface_tension=mueller2003"]
    # the scene text travels with the case, as execute() sends it to a worker (and as it
    # must once tests/bench/test_bench_dask.py has left Dask's uploaded copy of the module in
    # sys.modules, whose SCENES folder is Dask's scratch space)
    text = (BENCH.parent / "scenes" / "droplet.toml").read_text()
    paper, mueller = (A.run_case(dict(c, threads=1, scene_toml=text)) for c in cases)
    for r in (paper, mueller):
        assert r["status"] == "ok", r.get("message")
        assert r["surface_particles"] > 100
        assert math.isfinite(r["laplace_jump_error"])
        assert abs(r["error"] - abs(r["kappa_r_over_2"] - 1.0)) < 1e-15
    assert paper["error"] < 0.25  # the validation test's bound at R/d = 6 and 10
    assert abs(paper["laplace_jump_error"]) < 0.25  # Young-Laplace, the same bound
    assert mueller["error"] > 3.0 * paper["error"]
