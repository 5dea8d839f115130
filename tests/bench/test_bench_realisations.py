"""benchmarks/accuracy_cost.py: each repeat runs from its own round-off realisation, and a
case's error is the median repeat's, with the range beside it."""
from __future__ import annotations

import numpy as np

from _bench import BENCH, bench_modules


def _modules():
    return bench_modules("accuracy_cases", "accuracy_cost")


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


def test_a_perturbed_start_reorders_the_fluid_and_moves_it_by_at_most_1e9_d():
    """Realisation k > 0: the same particles (by id), the fluid stored in another order, each
    moving particle within 1e-9 d of where the lattice put it; the same seed, the same start."""
    A, _ = _modules()
    case = next(c for c in A.build_cases(quick=True) if c["study"] == "hydrostatic")
    # the scene's text in the case, as execute() sends it: the module may be a copy that a
    # Dask test uploaded elsewhere (tests/bench/test_bench_dask.py), away from scenes/
    case["scene_toml"] = (BENCH.parent / "scenes" / "hydrostatic_tank.toml").read_text()
    d = case["d"]
    sets = [f"simulation.particle_spacing={d}", f"container.upper=[0.2, {4 * d}, 0.4]",
            f"bodies[0].upper=[0.2, {4 * d}, 0.3]"]
    lattice = A._load(dict(case, perturb_seed=0), sets).state
    moved = A._load(dict(case, perturb_seed=3), sets).state
    again = A._load(dict(case, perturb_seed=3), sets).state
    other = A._load(dict(case, perturb_seed=4), sets).state
    nb, n = lattice.n_boundary, lattice.n
    assert np.array_equal(moved.x[:nb], lattice.x[:nb])  # walls stay
    assert not np.array_equal(moved.id[nb:n], lattice.id[nb:n])  # stored in another order
    assert not np.array_equal(moved.id[nb:n], other.id[nb:n])  # another seed, another order
    by_id = lambda st: st.x[nb:n][np.argsort(st.id[nb:n])]  # noqa: E731
    shift = np.abs(by_id(moved) - by_id(lattice))
    assert 0.5e-9 * d < shift.max() <= A.PERTURB_AMPLITUDE * d * (1 + 1e-6)
    assert np.array_equal(moved.x[:n], again.x[:n])  # seeded: the same realisation again
    assert np.array_equal(moved.id[:n], again.id[:n])
    # the renumbered fluid is still grouped by cell
    cells = A._load(dict(case, perturb_seed=3), sets).cells
    keys = cells.cell_keys(moved.x[nb:n])
    assert np.all(np.diff(keys) >= 0)
