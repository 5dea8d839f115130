"""benchmarks/accuracy_cost.py runs its cases on a local process pool or a Dask cluster:
both must give the same measurements (the simulation is deterministic at a fixed thread
count; only the wall times differ)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from _bench import BENCH, bench_modules


def _tiny_cases():
    (A,) = bench_modules("accuracy_cases")
    quick = A.build_cases(quick=True)
    # the two cheapest quick cases: the two-fluid pair at d = 4 cm (70 particles, 0.2 s)
    cases = [c for c in quick if c["study"] == "two_fluids"][:2]
    assert len(cases) == 2
    return A, cases


MEASURED = ("status", "error", "steps", "simulated_s", "moving_particles", "light_rms_speed",
            "interface_shift_d", "max_density_error")


def test_dask_cluster_and_process_pool_agree():
    distributed = pytest.importorskip("dask.distributed")
    A, cases = _tiny_cases()
    pooled = A.execute(cases, workers=2, progress=lambda s: None)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dasked = A.execute(cases, scheduler=cluster.scheduler_address, progress=lambda s: None)
        with distributed.Client(cluster.scheduler_address) as client:
            shipped = client.run(lambda: getattr(__import__("sys").modules.get("accuracy_cases"),
                                                 "__file__", None))
    # the workers ran the copy shipped to them; this process keeps its own module (the
    # scheduler of a LocalCluster runs here, and once reloaded it from the shipped copy)
    assert len(shipped) == 2
    for path in shipped.values():
        assert path is not None and Path(path).name == "accuracy_cases.py"
        assert Path(path).parent != BENCH
    assert sys.modules["accuracy_cases"] is A and Path(A.__file__).parent == BENCH
    assert Path(A.SCENES).parent == BENCH.parent
    assert [r["id"] for r in pooled] == [c["id"] for c in cases]
    assert [r["id"] for r in dasked] == [c["id"] for c in cases]
    for p, d in zip(pooled, dasked):
        assert p["status"] == "ok", p.get("message")
        assert {k: p.get(k) for k in MEASURED} == {k: d.get(k) for k in MEASURED}
        assert p["wall_per_sim_s"] > 0 and d["wall_per_sim_s"] > 0
    # the two cases differ (number density vs standard density), so nothing was mixed up
    assert pooled[0]["error"] != pooled[1]["error"]


def test_runs_of_different_studies_combine_into_one_table(tmp_path):
    """``accuracy_cost.py --from-json a.json b.json``: runs of disjoint ``--only`` studies
    (the committed full study, a single run, split in two) make one
    table with every case, each study's
    Pareto front and ratios as in the whole run, and each part's machine line; a study in
    two files is taken from the later one (a rerun of one study replaces it)."""
    import json

    (AC,) = bench_modules("accuracy_cost")
    whole = json.loads((BENCH / "results" / "accuracy_cost.json").read_text())
    studies = sorted({r["study"] for r in whole["results"]})
    assert len(studies) >= 2
    a, b = dict(whole), dict(whole)
    a["results"] = [dict(r) for r in whole["results"] if r["study"] == studies[0]]
    b["results"] = [dict(r) for r in whole["results"] if r["study"] != studies[0]]
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    assert AC.main(["--from-json", str(pa), str(pb), "--out", str(tmp_path), "--name", "ab"]) == 0
    ab = json.loads((tmp_path / "ab.json").read_text())
    key = lambda r: (r["study"], r["label"])  # noqa: E731
    got = {key(r): r for r in ab["results"]}
    assert set(got) == {key(r) for r in whole["results"]}
    for r in whole["results"]:
        for field in ("error", "wall_per_sim_s", "pareto", "time_vs_default"):
            assert got[key(r)][field] == r[field], (key(r), field)
    md = (tmp_path / "ab.md").read_text()
    assert md.count("Machine:") == 2 and studies[0] in md
    # rerun of studies[0] (its errors marked) spliced into the whole run
    rerun = dict(a)
    rerun["results"] = [dict(r, error=r["error"] * 2 if r["error"] else r["error"])
                        for r in a["results"]]
    pw, pr = tmp_path / "whole.json", tmp_path / "rerun.json"
    pw.write_text(json.dumps(whole))
    pr.write_text(json.dumps(rerun))
    assert AC.main(["--from-json", str(pw), str(pr), "--out", str(tmp_path), "--name", "wr"]) == 0
    wr = json.loads((tmp_path / "wr.json").read_text())
    assert sorted(key(r) for r in wr["results"]) == sorted(key(r) for r in whole["results"])
    for r in wr["results"]:
        src = rerun if r["study"] == studies[0] else whole
        want = next(x for x in src["results"] if key(x) == key(r))
        assert r["error"] == want["error"], key(r)
    assert [p["studies"] for p in wr["parts"]] == [studies[1:], [studies[0]]]
