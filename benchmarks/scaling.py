"""How time and memory grow with the particle count: the dam break from 10^4 to 10^6 particles.

    python benchmarks/scaling.py                 # full: about 10k ... 1M water particles
    python benchmarks/scaling.py --quick         # seconds-long smoke run (350 ... 2,800)

``scenes/dam_break.toml`` at a range of particle spacings d (N = 0.0224 m^3 / d^3 water
particles, plus two layers of wall particles on the 2.1 m^2 box; d = 4 cm / k so that d
divides the box and the column). Each size runs in a fresh
subprocess so that its peak resident set size (``ru_maxrss``) is its own: the process
first steps a tiny dam break (Numba compilation or cache load, the baseline RSS), then
assembles the size, takes ``--warmup`` steps and times ``--repeats`` runs of a few steps
(more at small sizes, about 3 million particle-steps a run, at least 3 steps). Reported
per size: ms per step, microseconds per particle-step (moving, and all particles), peak
RSS, bytes per particle above the baseline, sphsolid's own memory estimate (what
``sphsolid validate`` prints) and the set-up time. Fits: log-log slope of time per step
and of memory against the particle count (1 = linear growth) and least-squares lines.

Writes ``benchmarks/results/scaling.{md,json,png}`` (the plot needs matplotlib).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

SCENE = C.SCENES / "dam_break.toml"
COLUMN_VOLUME = 0.2 * 0.28 * 0.4  # m^3
# d must divide the box and the column (multiples of 4 cm): d = 4 cm / k
FULL_SPACINGS = [0.04 / k for k in (3, 4, 5, 7, 10, 15)]  # 9,450 ... 1,181,250 water
QUICK_SPACINGS = [0.04, 0.02, 0.04 / 3]


def worker(d: float, threads: int, warmup: int, repeats: int, target: float) -> dict:
    import numba

    from sphsolid import api

    numba.set_num_threads(threads)
    rss_imports = C.current_rss_bytes()
    # tiny run: every kernel compiled (or loaded from the cache) before the baseline
    s0 = api.simulation(SCENE, ["simulation.particle_spacing=0.04"])
    for _ in range(3):
        s0.step()
    del s0
    import gc

    gc.collect()
    rss_base = C.current_rss_bytes()
    peak_base = C.peak_rss_bytes()
    t0 = time.perf_counter()
    sim = api.simulation(SCENE, [f"simulation.particle_spacing={d}"])
    setup = time.perf_counter() - t0
    st = sim.state
    n_moving, n_total = st.n - st.n_boundary, st.n
    for _ in range(warmup):
        sim.step()
    steps = int(min(200, max(3, round(target / n_total))))
    per_step, per_pass = [], {p: [] for p in sim.timers}
    for _ in range(repeats):
        before = dict(sim.timers)
        sim.t_next_frame = math.inf
        a = time.perf_counter()
        for _ in range(steps):
            sim.step()
        per_step.append((time.perf_counter() - a) / steps)
        for p in sim.timers:
            per_pass[p].append((sim.timers[p] - before[p]) / steps)
    peak = C.peak_rss_bytes()
    ms = 1e3 * C.median(per_step)
    return {
        "d": d, "moving_particles": n_moving, "wall_particles": st.n_boundary,
        "total_particles": n_total, "threads": numba.get_num_threads(),
        "setup_s": setup, "warmup_steps": warmup, "steps_per_repeat": steps,
        "repeats": repeats, "ms_per_step_all": [1e3 * x for x in per_step],
        "ms_per_step": ms, "us_per_moving_particle_step": 1e3 * ms / n_moving,
        "us_per_particle_step": 1e3 * ms / n_total,
        "ms_per_pass": {p: 1e3 * C.median(v) for p, v in per_pass.items()},
        "rss_after_imports": rss_imports, "rss_baseline": rss_base,
        "peak_rss_baseline": peak_base, "peak_rss": peak,
        "bytes_above_baseline": peak - rss_base,
        "bytes_per_particle": (peak - rss_base) / n_total,
        "bytes_per_moving_particle": (peak - rss_base) / n_moving,
        "estimate_bytes": sim.asm.memory_bytes(),
    }


def fit(xs, ys) -> dict:
    import numpy as np

    x, y = np.asarray(xs, float), np.asarray(ys, float)
    if len(x) < 2:
        return {}
    slope, icpt = np.polyfit(np.log10(x), np.log10(y), 1)
    a, b = np.polyfit(x, y, 1)
    pred = a * x + b
    r2 = 1 - np.sum((y - pred) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-300)
    return {"loglog_slope": float(slope), "loglog_intercept": float(icpt),
            "linear_per_particle": float(a), "linear_offset": float(b), "linear_r2": float(r2)}


def render(res: dict) -> str:
    L = ["# Scaling with particle count: the dam break", ""]
    L += C.machine_md(res["machine"]) + [""]
    L += [f"`scenes/dam_break.toml` at each spacing d, {res['threads']} threads, one fresh "
          f"process per size; median of {res['repeats']} timed runs after {res['warmup']} "
          f"warm-up steps. Bytes per particle: peak RSS above the baseline (the process after "
          f"a tiny compiled run) over all particles (water + walls).", ""]
    rows = []
    for r in res["sizes"]:
        if "error" in r:
            msg = " ".join(r["error"].split())[-120:].replace("|", "/")
            rows.append([r["d"], "error: " + msg] + [None] * 9)
            continue
        rows.append([r["d"], f"{r['moving_particles']:,}", f"{r['wall_particles']:,}",
                     r["ms_per_step"], r["us_per_moving_particle_step"], r["us_per_particle_step"],
                     r["peak_rss"] / 2 ** 20, r["bytes_per_particle"],
                     r["estimate_bytes"] / 2 ** 20, r["setup_s"], r["steps_per_repeat"]])
    L += C.md_table(["d [m]", "water", "walls", "ms per step", "µs per water particle-step",
                     "µs per particle-step (all)", "peak RSS [MiB]", "bytes per particle",
                     "estimate [MiB]", "set-up [s]", "steps per run"], rows)
    f = res.get("fits", {})
    if f.get("time"):
        t, m = f["time"], f.get("memory", {})
        L += ["", f"Fit against all particles N: time per step ∝ N^{t['loglog_slope']:.3f} "
                  f"(linear fit {t['linear_per_particle'] * 1e9:.3g} ns per particle + "
                  f"{t['linear_offset'] * 1e3:.3g} ms, R² = {t['linear_r2']:.4f})"
              + (f"; memory above baseline ∝ N^{m['loglog_slope']:.3f} "
                 f"({m['linear_per_particle']:.0f} bytes per particle + "
                 f"{m['linear_offset'] / 2 ** 20:.1f} MiB, R² = {m['linear_r2']:.4f})." if m else ".")]
    tw = f.get("time_vs_water")
    if tw:
        L += ["", f"Fit against the water (moving) particles, whose neighbour loops are the "
                  f"work (walls are only neighbours): time per step ∝ N_water^"
                  f"{tw['loglog_slope']:.3f} (linear fit {tw['linear_per_particle'] * 1e9:.3g} ns "
                  f"per water particle + {tw['linear_offset'] * 1e3:.3g} ms, "
                  f"R² = {tw['linear_r2']:.5f})."]
    if res.get("plot"):
        L += ["", f"Plot: `{res['plot']}`."]
    return "\n".join(L)


def plot(res: dict, path: Path) -> str | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np
    except ImportError:
        print("matplotlib not installed (pip install -e '.[plot]'): no plot", file=sys.stderr)
        return None
    ok = [r for r in res["sizes"] if "error" not in r]
    if not ok:
        return None
    n = np.array([r["total_particles"] for r in ok], float)
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.4))
    ms = np.array([r["ms_per_step"] for r in ok])
    a1.loglog(n, ms, "o-", label="measured")
    t = res["fits"].get("time")
    if t:
        a1.loglog(n, 10 ** t["loglog_intercept"] * n ** t["loglog_slope"], "--",
                  label=f"fit ∝ N^{t['loglog_slope']:.2f}")
        a1.loglog(n, ms[0] * n / n[0], ":", color="gray", label="linear from the smallest")
    a1.set_xlabel("particles (water + walls)")
    a1.set_ylabel("ms per step")
    a1.legend(fontsize=8)
    a1.grid(True, which="both", alpha=0.3)
    a2.semilogx(n, [r["us_per_particle_step"] for r in ok], "o-", label="all particles")
    a2.semilogx(n, [r["us_per_moving_particle_step"] for r in ok], "s-", label="water particles")
    a2.set_xlabel("particles (water + walls)")
    a2.set_ylabel("µs per particle-step")
    a2.set_ylim(bottom=0)
    a2.legend(fontsize=8)
    a2.grid(True, which="both", alpha=0.3)
    mem = np.array([r["bytes_above_baseline"] for r in ok], float) / 2 ** 20
    a3.loglog(n, mem, "o-", label="peak RSS above baseline")
    a3.loglog(n, [r["estimate_bytes"] / 2 ** 20 for r in ok], "s--", label="sphsolid estimate")
    a3.set_xlabel("particles (water + walls)")
    a3.set_ylabel("MiB")
    a3.legend(fontsize=8)
    a3.grid(True, which="both", alpha=0.3)
    m = res["machine"]
    fig.suptitle(f"Dam break scaling ({m['cpu_count']} CPUs, {res['threads']} threads, load "
                 f"{m['loadavg_start'][:1]}{', quick' if res['quick'] else ''})", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--spacings", type=float, nargs="+", default=None,
                    help=f"particle spacings d [m] (default {FULL_SPACINGS})")
    ap.add_argument("--warmup", type=int, default=2, help="untimed steps per size")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--target", type=float, default=3e6,
                    help="particle-steps per timed run (sets the steps, 3..200)")
    ap.add_argument("--timeout", type=float, default=1800, help="seconds per size")
    ap.add_argument("--quick", action="store_true", help="smoke run: 3 small sizes")
    ap.add_argument("--out", default=None)
    ap.add_argument("--name", default=None)
    ap.add_argument("--worker", type=float, help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        r = worker(args.worker, args.threads, args.warmup, args.repeats, args.target)
        Path(args.result).write_text(json.dumps(r))
        return 0
    name = args.name or ("scaling_quick" if args.quick else "scaling")
    spacings = args.spacings or (QUICK_SPACINGS if args.quick else FULL_SPACINGS)
    if args.quick:
        args.target = min(args.target, 2e5)
    info = C.machine_info(args.threads)
    sizes = []
    import tempfile

    with tempfile.TemporaryDirectory(prefix="sphsolid_scaling_") as tmp:
        for d in spacings:
            est = COLUMN_VOLUME / d ** 3
            print(f"[scaling] d = {d:g} m (~{est:,.0f} water particles)", flush=True)
            rfile = os.path.join(tmp, f"r_{d:g}.json")
            cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", repr(d),
                   "--result", rfile, "--threads", str(args.threads), "--warmup",
                   str(args.warmup), "--repeats", str(args.repeats), "--target", str(args.target)]
            env = dict(os.environ, NUMBA_NUM_THREADS=str(max(args.threads, 1)))
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout,
                                   env=env)
                if p.returncode != 0 or not os.path.exists(rfile):
                    sizes.append({"d": d, "error": f"exit {p.returncode}: "
                                                   f"{(p.stderr or p.stdout)[-500:]}"})
                else:
                    sizes.append(json.loads(Path(rfile).read_text()))
            except subprocess.TimeoutExpired:
                sizes.append({"d": d, "error": f"timed out after {args.timeout} s"})
            r = sizes[-1]
            if "error" in r:
                print(f"[scaling]   {r['error'][:300]}", flush=True)
            else:
                print(f"[scaling]   {r['total_particles']:,} particles: {r['ms_per_step']:.1f} ms "
                      f"per step, {r['us_per_particle_step']:.3f} us per particle-step, peak RSS "
                      f"{r['peak_rss'] / 2 ** 20:.0f} MiB, {r['bytes_per_particle']:.0f} B per "
                      f"particle", flush=True)
    ok = [r for r in sizes if "error" not in r]
    fits = {}
    if len(ok) >= 2:
        n = [r["total_particles"] for r in ok]
        fits["time"] = fit(n, [r["ms_per_step"] / 1e3 for r in ok])
        fits["memory"] = fit(n, [max(r["bytes_above_baseline"], 1) for r in ok])
        fits["time_vs_water"] = fit([r["moving_particles"] for r in ok],
                                    [r["ms_per_step"] / 1e3 for r in ok])
    res = {"study": "scaling", "quick": args.quick, "threads": args.threads,
           "warmup": args.warmup, "repeats": args.repeats, "sizes": sizes, "fits": fits,
           "machine": C.finish_machine(info)}
    out = Path(args.out) if args.out else C.RESULTS
    out.mkdir(parents=True, exist_ok=True)
    png = plot(res, out / f"{name}.png")
    res["plot"] = C.rel(png) if png else None
    md = render(res)
    C.write_results(name, res, md, out)
    print(md)
    print(f"\nwrote {out / name}.md, .json{' and .png' if png else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
