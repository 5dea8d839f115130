"""benchmarks/accuracy_cost.py: each repeat runs from its own round-off realisation, and a
case's error is the median repeat's, with the range beside it."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"


def _modules():
    sys.path.insert(0, str(BENCH))
    try:
        import accuracy_cases as A
        import accuracy_cost as AC
    finally:
        sys.path.remove(str(BENCH))
    return A, AC


def _rec(error, wall, status="ok", seed=0, steps=10):
    return {"id": 0, "study": "hydrostatic", "label": "x", "default": True, "status": status,
            "error": error, "wall_per_sim_s": wall, "perturb_seed": seed, "steps": steps}


def test_combine_takes_the_median_repeat_and_reports_the_range():
    _, AC = _modules()
    runs = [[_rec(0.05, 3.0, seed=0, steps=1)], [_rec(0.09, 1.0, seed=1, steps=2)],
            [_rec(0.07, 2.0, seed=2, steps=3)]]
    (r,) = AC.combine(runs)
    assert r["error"] == 0.07 and r["steps"] == 3  # the median repeat's whole record
    assert r["error_range"] == [0.05, 0.09]
    assert r["error_all"] == [0.05, 0.09, 0.07] and r["perturb_seeds"] == [0, 1, 2]
    assert r["wall_per_sim_s"] == 2.0 and r["status"] == "ok"
    # an even count: the lower of the two middle errors
    (r,) = AC.combine(runs[:2])
    assert r["error"] == 0.05


def test_a_failed_repeat_fails_the_case_and_says_how_many():
    _, AC = _modules()
    runs = [[_rec(0.05, 3.0)], [_rec(None, None, status="unstable", seed=1)], [_rec(0.07, 2.0)]]
    (r,) = AC.combine(runs)
    assert r["status"] == "unstable (1 of 3 repeats)" and r["error"] is None
    assert r["error_range"] == [0.05, 0.07]
    AC.annotate([r])  # no Pareto point, no ratio, no crash
    assert r["pareto"] is False and r["time_vs_default"] is None


def test_a_perturbed_start_moves_each_moving_particle_by_at_most_1e9_d():
    A, _ = _modules()
    case = next(c for c in A.build_cases(quick=True) if c["study"] == "hydrostatic")
    # the scene's text in the case, as execute() sends it: the module may be a copy that a
    # Dask test uploaded elsewhere (tests/test_bench_dask.py), away from scenes/
    case["scene_toml"] = (BENCH.parent / "scenes" / "hydrostatic_tank.toml").read_text()
    d = case["d"]
    sets = [f"simulation.particle_spacing={d}", f"container.upper=[0.2, {4 * d}, 0.4]",
            f"bodies[0].upper=[0.2, {4 * d}, 0.3]"]
    lattice = A._load(dict(case, perturb_seed=0), sets).state
    moved = A._load(dict(case, perturb_seed=3), sets).state
    again = A._load(dict(case, perturb_seed=3), sets).state
    nb, n = lattice.n_boundary, lattice.n
    shift = np.abs(moved.x[:n] - lattice.x[:n])
    assert np.all(shift[:nb] == 0.0)  # walls stay
    assert 0.5e-9 * d < shift[nb:].max() <= A.PERTURB_AMPLITUDE * d * (1 + 1e-6)
    assert np.array_equal(moved.x[:n], again.x[:n])  # seeded: the same realisation again
