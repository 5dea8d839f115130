"""Side-by-side (A/B) timing of one change: a speed setting, a git revision, an interface model.

    sphsolid run scenes/duck_sink.toml --out /tmp/ds --set simulation.end_time=0.3
    python benchmarks/ab.py setting scenes/duck_sink.toml /tmp/ds neighbor_patch
    python benchmarks/ab.py revision BASE scenes/duck_sink.toml /tmp/ds
    python benchmarks/ab.py interface --threads 1

A change is measured only against its other side in the same run: both sides alternate
(A B, then B A, so that a change of the machine's load falls on both alike), and the
report is their ratio.

``setting SCENE OUT {neighbor_patch,cell_order}``: two simulations restored from
``OUT/checkpoint.npz`` (a run's last frame), A as shipped and B with the setting off:
``neighbor_patch`` (B searches the cells as soon as one particle has moved half the skin)
or ``cell_order`` (A renumbers its fluid particles once, as a frame start does, B keeps
the stored order; meaningful on a checkpoint written without the renumbering, or after a
long stretch of flow). They alternate chunks of ``--steps`` steps on one Numba thread,
timed in CPU time (``time.process_time``), which other use of a shared machine (the
hypervisor's steal time) disturbs less than wall time. Prints the medians of
``--repeats`` chunks and off / on.

``revision BASE SCENE OUT``: the same restored state stepped under the git revision
``BASE`` (checked out, detached, into a temporary ``git worktree``) and under the working
tree. Each repeat runs one fresh process per side, alternating; each process restores the
checkpoint (both revisions must read its format), takes ``--warm`` steps, then
``--chunks`` chunks of ``--steps`` steps in CPU time on ``--threads`` Numba threads, and
reports its median chunk and the wall time per pass. Each side has its own Numba cache
(one per source path), so its first repeat may compile: every repeat is printed and the
medians leave the first out. Prints a table; ``--json PATH`` also writes every number.

``formulation SCENE --set KEY=VALUE ...``: the scene as shipped (A) against the same scene
with the ``--set`` overrides (B, e.g. ``--set physics.delta_sph={}``), each advanced from
rest to ``--start`` seconds, then ``--steps`` whole steps of each, alternating, on
``--threads`` Numba threads. Prints the medians of wall and CPU time per step and B / A,
and each pass's wall time per step; ``--name`` writes ``benchmarks/results/NAME.{md,json}``.

``interface``: ``physics.pressure.interface = "density_weighted"`` against the paper's
``"mean"`` on ``scenes/two_fluids.toml`` (``--set`` changes it, e.g.
``--set materials[1].density=1.0`` for 1:1000): one simulation per setting, advanced
``--warmup`` steps, then the passes that make the pressure and artificial-viscosity
forces (one fused pass with ``"mean"``, two with ``"density_weighted"``) ``--repeats``
times and a whole step ``--steps`` times, alternating. Reports medians and 10th percentiles of wall and CPU time
and their ratios; writes ``benchmarks/results/interface_cost.{md,json}``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

SETTINGS = ("neighbor_patch", "cell_order")
INTERFACES = ("density_weighted", "mean")


# ----------------------------------------------------------------------------- setting
def cmd_setting(args) -> int:
    import numba

    numba.set_num_threads(1)
    a, b = C.restored(args.scene, args.out), C.restored(args.scene, args.out)
    if args.setting == "neighbor_patch":
        b.cells.patch_fraction = 0.0
    else:
        a.cell_order()
    for sim in (a, b):
        sim.cells.invalidate()
        C.steps(sim, 3)()
    t = C.alternate({"on": C.steps(a, args.steps), "off": C.steps(b, args.steps)}, args.repeats)
    ms = {k: [1e3 * cpu / args.steps for _, cpu in v] for k, v in t.items()}
    on, off = statistics.median(ms["on"]), statistics.median(ms["off"])
    print(f"{args.scene} from t = {a.t:.4g} s, {args.setting}: on {on:.2f} ms, off {off:.2f} ms "
          f"CPU per step (1 thread, medians of {args.repeats} chunks of {args.steps}); "
          f"off / on = {off / on:.3f}")
    for k in ("on", "off"):
        print(f"  chunks {k + ':':4s} " + ", ".join(f"{x:.2f}" for x in ms[k]))
    return 0


# ---------------------------------------------------------------------------- revision
def cmd_side(args) -> int:
    """One side of ``revision``, in its own process: the JSON line that ``run_side`` reads.
    ``sphsolid`` is the side's (first on ``PYTHONPATH``)."""
    import numba

    numba.set_num_threads(args.threads)
    import sphsolid

    sim = C.restored(args.scene, args.out)
    C.steps(sim, args.warm)()
    for k in sim.timers:
        sim.timers[k] = 0.0
    per = [1e3 * C.timed(C.steps(sim, args.steps))[1] / args.steps for _ in range(args.chunks)]
    n = args.chunks * args.steps
    print(json.dumps({"package": sphsolid.__file__, "t": sim.t,
                      "cpu_ms_per_step": statistics.median(per), "chunks": per,
                      "wall_ms_per_pass": {k: 1e3 * v / n for k, v in sim.timers.items()}}))
    return 0


def run_side(repo: str, args) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "side", os.path.abspath(args.scene),
           os.path.abspath(args.out), "--threads", str(args.threads), "--warm",
           str(args.warm), "--chunks", str(args.chunks), "--steps", str(args.steps)]
    env = dict(os.environ, PYTHONPATH=repo)
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=repo)
    if res.returncode != 0:
        raise SystemExit(f"{repo}: the timed process failed:\n{res.stderr[-2000:]}")
    d = json.loads(res.stdout.strip().splitlines()[-1])
    if not d["package"].startswith(os.path.realpath(repo)):
        raise SystemExit(f"{repo}: imported sphsolid from {d['package']}, not this tree")
    return d


def cmd_revision(args) -> int:
    here = str(C.ROOT)
    with tempfile.TemporaryDirectory(prefix="sphsolid_ab_") as tmp:
        base_dir = os.path.join(tmp, "base")
        subprocess.run(["git", "-C", here, "worktree", "add", "--detach", base_dir, args.base],
                       check=True, capture_output=True)
        try:
            runs = {"base": [], "work": []}
            for _ in range(args.repeats):
                runs["base"].append(run_side(base_dir, args))
                runs["work"].append(run_side(here, args))
        finally:
            subprocess.run(["git", "-C", here, "worktree", "remove", "--force", base_dir],
                           capture_output=True)
    use = slice(1, None) if args.repeats > 1 else slice(None)
    med = {k: statistics.median(r["cpu_ms_per_step"] for r in v[use]) for k, v in runs.items()}
    print(f"{args.scene} from t = {runs['work'][0]['t']:.4g} s, {args.threads} thread(s), "
          f"CPU ms per step (median chunk per process; first repeat left out of the medians)")
    for k in ("base", "work"):
        print(f"  {k:5s} {med[k]:8.3f}   repeats: "
              + ", ".join(f"{r['cpu_ms_per_step']:.3f}" for r in runs[k]))
    print(f"  base / work = {med['base'] / med['work']:.3f}")
    passes = list(runs["work"][0]["wall_ms_per_pass"])
    for p in dict.fromkeys(list(runs["base"][0]["wall_ms_per_pass"]) + passes):
        vals = {k: statistics.median(r["wall_ms_per_pass"].get(p, 0.0) for r in v[use])
                for k, v in runs.items()}
        print(f"  {p:36s} base {vals['base']:7.3f}  work {vals['work']:7.3f} ms (wall)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"base": args.base, "scene": args.scene, "threads": args.threads,
                       "median_cpu_ms": med, "runs": runs}, f, indent=1)
    return 0


# ------------------------------------------------------------------------- formulation
def cmd_formulation(a) -> int:
    import numba

    from sphsolid import api

    numba.set_num_threads(a.threads)
    info = C.machine_info(a.threads)
    sides = {"A": [], "B": list(a.sets)}
    sims = {}
    for k, sets in sides.items():
        sim = api.simulation(a.scene, sets + ["simulation.end_time=100.0"])
        sim.advance_to(a.start)
        sim.t_next_frame = 100.0
        C.steps(sim, a.warmup)()
        for name in sim.timers:
            sim.timers[name] = 0.0
        sims[k] = sim
    t = C.alternate({k: sims[k].step for k in sides}, a.steps)
    info = C.finish_machine(info)
    res = {k: {"wall": spread([w for w, _ in v]), "cpu": spread([c for _, c in v]),
               "moving": int(sims[k].state.n - sims[k].state.n_boundary),
               "pass_wall_ms": {n: 1e3 * x / a.steps for n, x in sims[k].timers.items()}}
           for k, v in t.items()}
    ratio = {m: res["B"][m]["median_ms"] / res["A"][m]["median_ms"] for m in ("wall", "cpu")}
    sets = " ".join("--set " + x for x in a.sets)
    md = [f"# {Path(a.scene).stem}: {sets} against the scene as shipped", "",
          f"`python benchmarks/ab.py formulation {a.scene} {sets} --start {a.start:g}` "
          f"({a.threads} thread(s)): both advanced from rest to t = {a.start:g} s, "
          f"{a.warmup} steps more, then {a.steps} steps of each, alternating; medians.", ""]
    rows = [[k, res[k]["moving"], res[k]["wall"]["median_ms"], res[k]["cpu"]["median_ms"]]
            for k in sides]
    rows.append(["B / A", "", ratio["wall"], ratio["cpu"]])
    md += C.md_table(["side", "moving particles", "step wall ms", "step CPU ms"], rows)
    names = sorted(set(res["A"]["pass_wall_ms"]) | set(res["B"]["pass_wall_ms"]))
    md += ["", "Wall time per step by pass [ms]:", ""]
    md += C.md_table(["pass", "A", "B"], [[n, res["A"]["pass_wall_ms"].get(n, ""),
                                           res["B"]["pass_wall_ms"].get(n, "")] for n in names])
    md += [""] + C.machine_md(info)
    print("\n".join(md))
    if a.name:
        args = {k: v for k, v in vars(a).items() if k != "func"}
        out = C.write_results(a.name, {"machine": info, "args": args, "results": res,
                                       "ratios": ratio}, "\n".join(md), a.out)
        print(f"wrote {out / a.name}.md and .json")
    return 0


# --------------------------------------------------------------------------- interface
def interface_sim(iface: str, sets: list[str], warmup: int):
    from sphsolid import api

    sim = api.simulation(C.SCENES / "two_fluids.toml",
                         list(sets) + [f'physics.pressure.interface="{iface}"',
                                       "simulation.end_time=100.0"])
    sim.t_next_frame = 100.0
    C.steps(sim, warmup)()
    return sim


def spread(xs: list[float]) -> dict:
    s = sorted(xs)
    return {"median_ms": 1e3 * statistics.median(s), "p10_ms": 1e3 * s[len(s) // 10]}


#: the passes that make the pressure and artificial-viscosity forces: one fused pass with
#: the mean interface, two passes with the density-weighted one
PRESSURE_PASSES = ("pressure", "artificial_viscosity", "pressure_and_artificial_viscosity")


def cmd_interface(a) -> int:
    import numba

    numba.set_num_threads(a.threads)
    info = C.machine_info(a.threads)
    sims = {k: interface_sim(k, a.sets, a.warmup) for k in INTERFACES}
    press = {k: [p for p in s.passes if p.name in PRESSURE_PASSES] for k, s in sims.items()}
    kinds = {k: " + ".join(type(p).__name__ for p in v) for k, v in press.items()}
    assert "PressureForceDensityWeighted" in kinds["density_weighted"], kinds
    assert "PressureForceDensityWeighted" not in kinds["mean"], kinds

    def run_pressure(k):
        def run():
            for p in press[k]:
                p.run(sims[k])
        return run

    n = sims["mean"].state.n - sims["mean"].state.n_boundary
    t = {k: {} for k in INTERFACES}
    for what, reps, fn in (("pass", a.repeats, run_pressure),
                           ("step", a.steps, lambda k: sims[k].step)):
        for k, v in C.alternate({k: fn(k) for k in INTERFACES}, reps).items():
            t[k][what + "_wall"] = [w for w, _ in v]
            t[k][what + "_cpu"] = [c for _, c in v]
    info = C.finish_machine(info)
    res = {k: {m: spread(v) for m, v in t[k].items()} for k in INTERFACES}
    cols = ("pass_cpu", "pass_wall", "step_cpu", "step_wall")
    ratio = {m: res["density_weighted"][m]["median_ms"] / res["mean"][m]["median_ms"]
             for m in cols}
    rows = [[k, kinds[k]] + [res[k][m]["median_ms"] for m in cols] for k in INTERFACES]
    rows.append(["ratio density_weighted / mean", ""] + [ratio[m] for m in cols])
    sets = "".join(" --set " + s for s in a.sets)
    md = [f"# Interface pair pressure: cost ({n:,} moving particles, {a.threads} thread(s))", "",
          f"`scenes/two_fluids.toml`{sets}; medians of {a.repeats} runs of the pressure and "
          f"artificial-viscosity passes and {a.steps} steps per setting, alternating.", ""]
    md += C.md_table(["interface", "passes", "pressure + AV CPU ms", "pressure + AV wall ms",
                      "step CPU ms", "step wall ms"], rows)
    md += [""] + C.machine_md(info)
    args = {k: v for k, v in vars(a).items() if k != "func"}
    out = C.write_results(a.name, {"machine": info, "particles": n, "args": args,
                                   "results": res, "ratios": ratio, "classes": kinds},
                          "\n".join(md), a.out)
    print("\n".join(md))
    print(f"wrote {out / a.name}.md and .json")
    return 0


# -------------------------------------------------------------------------------- main
def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True,
                         metavar="{setting,revision,formulation,interface}")

    def restored_args(p):
        p.add_argument("scene")
        p.add_argument("out", help="a run's output folder (its checkpoint.npz)")

    p = sub.add_parser("setting", help="a speed setting on and off from a restored state")
    restored_args(p)
    p.add_argument("setting", choices=SETTINGS)
    p.add_argument("--steps", type=int, default=10, help="steps per timed chunk")
    p.add_argument("--repeats", type=int, default=7, help="chunks per simulation")
    p.set_defaults(func=cmd_setting)

    def chunk_args(p):
        p.add_argument("--threads", type=int, default=1)
        p.add_argument("--warm", type=int, default=5, help="untimed steps first")
        p.add_argument("--chunks", type=int, default=5, help="timed chunks per process")
        p.add_argument("--steps", type=int, default=20, help="steps per chunk")

    p = sub.add_parser("revision", help="a git revision against the working tree")
    p.add_argument("base", help="git revision to compare the working tree with")
    restored_args(p)
    chunk_args(p)
    p.add_argument("--repeats", type=int, default=4, help="processes per side")
    p.add_argument("--json", default=None, help="also write every number here")
    p.set_defaults(func=cmd_revision)

    p = sub.add_parser("side")  # one side of `revision`, run by it in a fresh process
    restored_args(p)
    chunk_args(p)
    p.set_defaults(func=cmd_side)

    p = sub.add_parser("formulation", help="a scene with --set overrides against as shipped")
    p.add_argument("scene")
    p.add_argument("--set", action="append", default=[], dest="sets", metavar="KEY=VALUE")
    p.add_argument("--start", type=float, default=0.5, help="simulated seconds before timing")
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--steps", type=int, default=60, help="timed steps per side")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    p.add_argument("--name", default=None, help="result file stem (default: print only)")
    p.set_defaults(func=cmd_formulation)

    p = sub.add_parser("interface", help="density-weighted against mean interface pressure")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=300, help="timings of the pressure passes per setting")
    p.add_argument("--steps", type=int, default=40, help="whole-step timings per setting")
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--set", action="append", default=[], dest="sets", metavar="KEY=VALUE")
    p.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    p.add_argument("--name", default="interface_cost", help="result file stem")
    p.set_defaults(func=cmd_interface)
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
