"""The physics validation tests run with another pressure solver: which pass, and what each
measures.

    python benchmarks/solver_validation.py                    # DFSPH, every case below
    python benchmarks/solver_validation.py --only cantilever  # the cases named so
    python benchmarks/solver_validation.py --set physics.pressure.density_tolerance=1e-3

Each case is a test function of ``tests/physics`` run as it is, with every scene it loads
given ``physics.pressure.model = "dfsph"`` (and the ``--set`` overrides) on top of its own
keys; a scene without ``[physics.pressure]`` is left as it is. The test's own assertions
(its tolerance, stated in its docstring and in ``docs/validation.md``) decide pass or
fail, and the line it prints is kept as the measurement. The tank and the dam break are
also slow tests with DFSPH (``tests/physics/test_validation.py``); the others are here,
where a run of several minutes each does not weigh on the test suite.

Writes ``benchmarks/results/solver_validation.{md,json}``.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import inspect
import io
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

TESTS = C.ROOT / "tests"

#: name -> (module of tests/physics, test function)
CASES = {
    "hydrostatic_tank": ("test_validation", "test_hydrostatic_tank_pressure"),
    "dam_break": ("test_validation", "test_dam_break_front_follows_martin_moyce"),
    "two_fluids": ("test_validation", "test_two_fluids_interface_number_density_vs_standard"),
    "cantilever": ("test_validation_solids",
                   "test_cantilever_first_mode_period_matches_euler_bernoulli"),
    "floating_block": ("test_validation_solids",
                       "test_floating_block_immersion_depth_matches_archimedes"),
    "heavy_sphere": ("test_validation_solids",
                     "test_heavy_sphere_initial_acceleration_includes_added_mass"),
    "duck_sink": ("test_duck_scenes",
                  "test_duck_sink_reaches_the_bottom_and_rests_with_no_water_inside"),
    "duck_float": ("test_duck_scenes", "test_duck_float_floats_about_ten_percent_submerged"),
}


def with_solver(overrides):
    """Make every scene the tests load carry ``overrides`` where it has a pressure."""
    from sphsolid.scene import loader

    original = loader.load_scene

    def load_scene(path, extra=()):
        scene = original(path, list(extra))
        if scene.physics.pressure is None:
            return scene
        return original(path, list(extra) + list(overrides))

    return original, load_scene


def run_case(name: str, load_scene) -> dict:
    sys.path.insert(0, str(TESTS / "physics"))
    sys.path.insert(0, str(TESTS))
    module_name, func_name = CASES[name]
    module = importlib.import_module(module_name)
    module.load_scene = load_scene
    func = getattr(module, func_name)
    kwargs = {}
    if "tmp_path" in inspect.signature(func).parameters:
        kwargs["tmp_path"] = Path(tempfile.mkdtemp(prefix="sphsolid_solver_"))
    printed = io.StringIO()
    t0 = time.perf_counter()
    status, detail = "pass", ""
    with contextlib.redirect_stdout(printed):
        try:
            func(**kwargs)
        except AssertionError as exc:
            status, detail = "fail", str(exc).splitlines()[0] if str(exc) else "assertion"
        except Exception as exc:  # an unstable run is a result here, not a crash
            status, detail = "error", f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
    lines = [x for x in printed.getvalue().splitlines() if x.strip()]
    return {"case": name, "test": f"tests/physics/{module_name}.py::{func_name}",
            "status": status, "detail": detail[:300], "printed": lines[-12:],
            "wall_s": time.perf_counter() - t0}


def render(res: dict) -> str:
    L = ["# The validation tests with another pressure solver", ""]
    L += C.machine_md(res["machine"]) + [""]
    L += [f"Every scene the tests load gets {res['overrides']} on top of its own keys; each "
          f"test's own tolerance decides. Single runs.", ""]
    rows = [[r["case"], r["status"] + (f": {r['detail']}" if r["detail"] else ""),
             "<br>".join(r["printed"][-3:]) or "-", r["wall_s"]] for r in res["cases"]]
    L += C.md_table(["case", "result", "what it printed (last lines)", "wall s"], rows)
    L += ["", "Tests: " + ", ".join(f"`{r['test']}`" for r in res["cases"])]
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", choices=sorted(CASES), default=None)
    ap.add_argument("--model", default="dfsph", help="physics.pressure.model (default dfsph)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument("--name", default="solver_validation")
    args = ap.parse_args(argv)
    import numba

    numba.set_num_threads(args.threads)
    overrides = [f'physics.pressure.model="{args.model}"'] + list(args.set)
    info = C.machine_info(args.threads)
    _, load_scene = with_solver(overrides)
    cases = []
    for name in args.only or list(CASES):
        print(f"[solver_validation] {name}", flush=True)
        cases.append(run_case(name, load_scene))
        print(f"  {cases[-1]['status']} {cases[-1]['detail']} ({cases[-1]['wall_s']:.0f} s)",
              flush=True)
    res = {"study": "solver_validation", "overrides": overrides, "threads": args.threads,
           "cases": cases, "machine": C.finish_machine(info)}
    md = render(res)
    out = C.write_results(args.name, res, md, args.out)
    print(md)
    print(f"\nwrote {out / args.name}.md and .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
