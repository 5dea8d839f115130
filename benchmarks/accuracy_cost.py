"""What accuracy costs in time: each knob that trades accuracy for speed, against a reference.

    python benchmarks/accuracy_cost.py                          # every case, all local cores
    python benchmarks/accuracy_cost.py --quick                  # tiny cases, seconds each
    python benchmarks/accuracy_cost.py --scheduler tcp://host:8786   # on a Dask cluster
    python benchmarks/accuracy_cost.py --list                   # the cases, without running

The knobs: speed of sound (``physics.pressure.speed_factor``: density error), particle
spacing, kernel (cubic vs mueller2003), ``support_ratio``, density model (number_density
vs standard), surface-tension model (paper_eq10 vs mueller2003) and the time step's
acoustic CFL number (``simulation.time_step.cfl``; ``--knob cfl`` runs those cases alone
with the defaults beside them), and the pressure solver (``--knob solver``: DFSPH,
``physics.pressure.model = "dfsph"``, at three density tolerances). Each case is measured
against an analytic or experimental reference (hydrostatic pressure, Martin & Moyce dam-break
front, the two-fluid interface at rest, the cantilever's Euler-Bernoulli period, the
droplet's Rayleigh period, the curvature of a relaxed static drop; see
``accuracy_cases.py``) and timed as wall seconds per
simulated second. The shipped defaults are the paper's operating point; every sweep
includes them.

Each case runs in its own process: a ``concurrent.futures.ProcessPoolExecutor`` over the
local cores (``--workers``, default cores // ``--threads``), or the Dask cluster at
``--scheduler ADDRESS`` (``pip install -e '.[dask]'``; the workers need sphsolid installed).
Cases run concurrently, one Numba thread each by default: their timings are comparable
with each other, not with a run that has the machine to itself. ``--repeats N`` runs the
whole set N times, repeat k from round-off realisation k - 1 (the first from the lattice as
built, each later one with its fluid particles stored in another order, so that every
neighbour sum runs in another order, and displaced by at most 1e-9 d, seeded: see
``accuracy_cases.py``), and reports each case's median time and median error with the
errors' range. One realisation of a sensitive case is a sample, not the answer: round-off
alone moves the error of the fragile cases (the hydrostatic tank, the droplet with
Müller's model) by tens of per cent. Default: 3 repeats, 1 with ``--quick``.

Writes ``benchmarks/results/accuracy_cost.{md,json,png}`` (the plot needs matplotlib,
the ``plot`` extra; without it the table and JSON are still written); a run of some knobs
(``--knob``) or studies (``--only``) writes ``accuracy_cost_<their names>.*`` instead, so
that it does not replace the full study.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402
import accuracy_cases as A  # noqa: E402

STUDY_TITLES = {
    "hydrostatic": "Hydrostatic tank: pressure error",
    "dam_break": "Dam break: front vs Martin & Moyce",
    "two_fluids": "Two fluids 1:10 at rest: spurious rms speed",
    "cantilever": "Cantilever: period vs Euler-Bernoulli",
    "droplet": "Droplet: period vs Rayleigh",
    "curvature": "Static drop: curvature vs 1/r",
}


def pareto(points):
    """Indices of the points (time, error) that no other point beats on both."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def combine(runs: list[list[dict]]) -> list[dict]:
    """One record per case from its repeats (one realisation each): the median time, and
    the record of the repeat with the median error (the lower middle one for an even count;
    its period, steps and the like go with it), with every repeat's error and seed beside.
    A case is ``ok`` only when every repeat is; otherwise the first failed repeat's record
    stands, its status naming how many of the repeats failed."""
    out = []
    for reps in zip(*runs):
        ok = [x for x in reps if x.get("status") == "ok"]
        if len(ok) == len(reps):
            by_error = sorted(ok, key=lambda x: x["error"])
            r = dict(by_error[(len(by_error) - 1) // 2])
        else:
            r = dict(next(x for x in reps if x.get("status") != "ok"))
            r["status"] = f"{r['status']} ({len(reps) - len(ok)} of {len(reps)} repeats)"
            r["error"] = None
        r["perturb_seeds"] = [x.get("perturb_seed", 0) for x in reps]
        r["error_all"] = [x.get("error") for x in reps]
        errs = [e for e in r["error_all"] if e is not None]
        r["error_range"] = [min(errs), max(errs)] if errs else None
        walls = [x.get("wall_per_sim_s") for x in ok]
        r["wall_per_sim_s_all"] = walls
        r["wall_per_sim_s"] = C.median(walls) if walls else None
        out.append(r)
    return out


def combine_parts(parts: list[dict]) -> dict:
    """One result from several runs (``--only``): their cases side by side, each run's
    machine line kept (``render`` prints them all). A study found in several files is taken
    from the last of them, whole: a rerun of one study replaces it."""
    if len({p["quick"] for p in parts}) > 1:
        raise SystemExit("--from-json: quick and full runs cannot be combined")
    source = {}  # study -> index of the last part that has it
    for k, p in enumerate(parts):
        for r in p["results"]:
            source[r["study"]] = k
    taken = [sorted(st for st, k in source.items() if k == i) for i in range(len(parts))]
    res = dict(parts[0])
    res["results"] = [r for i, p in enumerate(parts) for r in p["results"]
                      if source[r["study"]] == i]
    annotate(res["results"])
    res["parts"] = [{"studies": st, "executor": p["executor"], "threads": p["threads"],
                     "repeats": p["repeats"], "machine": p["machine"]}
                    for st, p in zip(taken, parts) if st]
    return res


def annotate(results: list[dict]) -> None:
    by_study = {}
    for r in results:
        by_study.setdefault(r["study"], []).append(r)
    for study, rs in by_study.items():
        ok = [r for r in rs if r["status"] == "ok"]
        base = next((r for r in rs if r["default"]), None)
        for r in rs:
            r["time_vs_default"] = (r["wall_per_sim_s"] / base["wall_per_sim_s"]
                                    if base and r["status"] == "ok" and base["status"] == "ok"
                                    else None)
            r["error_vs_default"] = (r["error"] / base["error"]
                                     if base and r["status"] == "ok" and base["status"] == "ok"
                                     and base["error"] else None)
            r["pareto"] = False
        front = pareto([(r["wall_per_sim_s"], max(r["error"], 1e-12)) for r in ok])
        for i in front:
            ok[i]["pareto"] = True


def render(res: dict) -> str:
    L = ["# What accuracy costs in time", ""]
    for part in res.get("parts") or [res]:
        if "parts" in res:
            L += [f"**{', '.join(part['studies'])}**: {part['executor']}, {part['threads']} "
                  f"Numba thread(s) per case, {part['repeats']} repeat(s).", ""]
        L += C.machine_md(part["machine"]) + [""]
    L += [f"{len(res['results'])} cases"
          + ("" if "parts" in res else
             f" on {res['executor']}, {res['threads']} Numba thread(s) per case, cases run "
             f"concurrently; {res['repeats']} repeat(s), median wall time") + ". "
          + ("Each repeat starts from its own round-off realisation (the lattice as "
             "built, then, seeded, the fluid particles stored in another order and every "
             "moving particle displaced by at most 1e-9 d; `accuracy_cases.py`); error = "
             "the median repeat's, error range = over the repeats. "
             if res.get("realisations") else "")
          + f"Wall time is the stepping alone (no first step, no set-up) per simulated second. "
          f"★ = shipped defaults (the paper's operating point); P = on the Pareto front "
          f"(nothing is both faster and more accurate).", ""]
    if res["quick"]:
        L += ["**Quick mode**: tiny, coarse cases that check the machinery; their errors say "
              "nothing about the method.", ""]
    by_study = {}
    for r in res["results"]:
        by_study.setdefault(r["study"], []).append(r)
    for study, rs in by_study.items():
        name = next((r.get("error_name") for r in rs if r.get("error_name")), "error")
        L += [f"## {STUDY_TITLES.get(study, study)}", "", f"Error: {name}.", ""]
        rows = []
        for r in rs:
            mark = ("★ " if r["default"] else "") + ("P" if r.get("pareto") else "")
            extra = ""
            if r.get("period_s") is not None:
                extra = f"T = {r['period_s']:.4g} s vs {r['reference_period_s']:.4g} s"
            elif study == "two_fluids" and r.get("interface_shift_d") is not None:
                extra = f"interface shift {r['interface_shift_d']:.2f} d"
            elif study == "curvature" and r.get("kappa_r_over_2") is not None:
                jump = r.get("laplace_jump_error")
                extra = (f"mean κ r/2 = {r['kappa_r_over_2']:.3f}, κ/(2/R) = "
                         f"{r['kappa_over_2_R']:.3f}"
                         + (f", Young–Laplace {jump:+.1%}" if jump is not None else ""))
            elif r.get("status") != "ok":
                extra = (r.get("message") or "")[:80]
            span = r.get("error_range")
            span = (f"{C._cell(span[0])}–{C._cell(span[1])}"
                    if span and len(r.get("error_all") or []) > 1 else None)
            rows.append([mark, r["label"], r.get("moving_particles"), r.get("steps"),
                         r.get("error"), span, r.get("wall_per_sim_s"), r.get("time_vs_default"),
                         r.get("error_vs_default"), r.get("max_density_error"), r["status"],
                         extra])
        L += C.md_table(["", "case", "particles", "steps", "error", "error range",
                         "wall s per sim s", "time vs ★", "error vs ★",
                         "max compression ρ/ρ0 − 1", "status", "note"], rows)
        L += [""]
    if res.get("plot"):
        L += [f"Plot: `{res['plot']}`."]
    return "\n".join(L)


def plot(res: dict, path: Path) -> str | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    except ImportError:
        print("matplotlib not installed (pip install -e '.[plot]'): no plot", file=sys.stderr)
        return None
    by_study = {}
    for r in res["results"]:
        by_study.setdefault(r["study"], []).append(r)
    n = len(by_study)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.4 * rows), squeeze=False)
    for ax, (study, rs) in zip(axes.flat, by_study.items()):
        ok = [r for r in rs if r["status"] == "ok" and r["error"] is not None]
        for r in ok:
            e = max(r["error"], 1e-6)
            ax.scatter(r["wall_per_sim_s"], e, s=28, color="tab:blue", zorder=3)
            span = r.get("error_range")
            if span and len(r.get("error_all") or []) > 1:  # the realisations' range
                ax.plot([r["wall_per_sim_s"]] * 2, [max(span[0], 1e-6), max(span[1], 1e-6)],
                        "-", color="tab:blue", lw=1.0, alpha=0.6, zorder=3)
            ax.annotate(r["label"].replace("shipped defaults", "").strip(),
                        (r["wall_per_sim_s"], e), fontsize=7, xytext=(4, 3),
                        textcoords="offset points")
        front = sorted((r for r in ok if r.get("pareto")), key=lambda r: r["wall_per_sim_s"])
        if front:
            ax.plot([r["wall_per_sim_s"] for r in front], [max(r["error"], 1e-6) for r in front],
                    "-o", color="tab:orange", lw=1.2, ms=9, mfc="none", label="Pareto front",
                    zorder=2)
        base = next((r for r in ok if r["default"]), None)
        if base:
            ax.scatter(base["wall_per_sim_s"], max(base["error"], 1e-6), marker="*", s=220,
                       color="tab:red", zorder=4, label="shipped defaults (paper's point)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # 1-2-5 labels; a decade is often all there is
            axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            axis.set_minor_formatter(NullFormatter())
        ax.set_title(STUDY_TITLES.get(study, study), fontsize=9)
        ax.set_xlabel("wall seconds per simulated second")
        ax.set_ylabel("relative error")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    m = res["machine"]
    fig.suptitle(f"What accuracy costs in time ({m['cpu_count']} CPUs, {res['threads']} thread(s) "
                 f"per case, load {m['loadavg_start'][:1]}{', quick' if res['quick'] else ''})",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny cases (seconds each)")
    ap.add_argument("--scheduler", metavar="ADDRESS",
                    help="run on the Dask cluster at ADDRESS (default: a local process pool)")
    ap.add_argument("--workers", type=int, default=None,
                    help="local pool size (default: cores // threads)")
    ap.add_argument("--threads", type=int, default=1, help="Numba threads per case")
    ap.add_argument("--repeats", type=int, default=None,
                    help="run every case N times; median time (default 3; 1 with --quick)")
    ap.add_argument("--only", nargs="+", choices=sorted(A.RUNNERS), help="these studies only")
    ap.add_argument("--knob", nargs="+", metavar="KNOB",
                    help="these knobs only (e.g. cfl), with each study's shipped defaults "
                         "beside them; a separate result, not for --from-json splicing")
    ap.add_argument("--list", action="store_true", help="print the cases and exit")
    ap.add_argument("--from-json", metavar="PATH", nargs="+",
                    help="re-render the table and plot of earlier runs' JSON; run nothing. "
                         "Several files (runs of --only studies) are combined; a study in "
                         "several is taken from the last")
    ap.add_argument("--out", default=None)
    ap.add_argument("--name", default=None,
                    help="result file stem (default accuracy_cost; accuracy_cost_KNOB... with "
                         "--knob, accuracy_cost_STUDY... with --only; _quick with --quick)")
    args = ap.parse_args(argv)
    name = args.name or "_".join(["accuracy_cost"] + sorted(args.knob or args.only or [])
                                 + (["quick"] if args.quick else []))
    if args.repeats is None:
        args.repeats = 1 if args.quick else 3
    if args.from_json:
        import json

        parts = [json.loads(Path(p).read_text()) for p in args.from_json]
        res = combine_parts(parts) if len(parts) > 1 else parts[0]
        name = args.name or Path(args.from_json[0]).stem
        out = Path(args.out) if args.out else Path(args.from_json[0]).parent
        return _emit(res, name, out)
    cases = A.build_cases(args.quick)
    if args.only:
        cases = [c for c in cases if c["study"] in args.only]
    if args.knob:
        studies = {c["study"] for c in cases if c["knob"] in args.knob}
        cases = [c for c in cases if c["study"] in studies
                 and (c["default"] or c["knob"] in args.knob)]
    if args.list:
        for c in cases:
            print(f"{c['id']:3d} {c['study']:<12s} {c['label']:<34s} d={c['d']} {c['overrides']}")
        return 0
    info = C.machine_info(args.threads)
    import os

    executor = (f"the Dask cluster at {args.scheduler}" if args.scheduler else
                f"a local ProcessPoolExecutor of "
                f"{args.workers or max(1, (os.cpu_count() or 1) // args.threads)} processes")
    runs = []
    for rep in range(args.repeats):
        print(f"[accuracy_cost] repeat {rep + 1}/{args.repeats}: {len(cases)} cases on {executor}",
              flush=True)
        runs.append(A.execute(cases, workers=args.workers, scheduler=args.scheduler,
                              threads=args.threads, progress=lambda s: print(s, flush=True),
                              perturb_seed=rep))
    results = combine(runs)
    annotate(results)
    res = {"study": "accuracy_cost", "quick": args.quick, "executor": executor,
           "scheduler": args.scheduler, "threads": args.threads, "repeats": args.repeats,
           "realisations": True, "results": results, "machine": C.finish_machine(info)}
    out = Path(args.out) if args.out else C.RESULTS
    return _emit(res, name, out)


def _emit(res: dict, name: str, out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    png = plot(res, out / f"{name}.png")
    res["plot"] = C.rel(png) if png else None
    md = render(res)
    C.write_results(name, res, md, out)
    print(md)
    print(f"\nwrote {out / name}.md, .json{' and .png' if res['plot'] else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
