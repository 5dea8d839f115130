"""The case list of benchmarks/accuracy_cost.py: the time-step knob (``--knob cfl``) and
stable case ids (a committed result's cases keep their ids when cases are added)."""
from __future__ import annotations

import json

from _bench import BENCH, bench_modules


def test_cfl_cases_set_the_time_step_rule_and_keep_the_defaults_beside_them():
    A, AC = bench_modules("accuracy_cases", "accuracy_cost")
    cases = A.build_cases()
    cfl = [c for c in cases if c["knob"] == "cfl"]
    assert {(c["study"], c["value"]) for c in cfl} == {
        (s, v) for s in ("hydrostatic", "dam_break", "two_fluids", "cantilever")
        for v in (0.2, 0.6)}
    for c in cfl:
        assert c["overrides"] == [f"simulation.time_step.cfl={c['value']}"]
        default = next(d for d in cases if d["study"] == c["study"] and d["default"])
        assert c["d"] == default["d"]  # the shipped spacing: only the time step differs
    # the scene loader accepts the override and it reaches the rule
    from sphsolid.scene import load_scene

    scene = load_scene(BENCH.parent / "scenes" / "dam_break.toml",
                       ["simulation.time_step.cfl=0.6"])
    assert scene.simulation.time_step.cfl == 0.6
    assert not [c for c in A.build_cases(quick=True) if c["knob"] == "cfl"]


def test_committed_cases_keep_their_ids():
    (A,) = bench_modules("accuracy_cases")
    by_id = {c["id"]: (c["study"], c["label"]) for c in A.build_cases()}
    committed = json.loads((BENCH / "results" / "accuracy_cost.json").read_text())
    for r in committed["results"]:
        assert by_id[r["id"]] == (r["study"], r["label"])
