"""What surface tension costs per step: the same particles stepped with the paper's model,
with Müller 2003's and with no surface tension, side by side in one process.

    python benchmarks/surface_tension_cost.py --threads 2 --steps 100 --repeats 5

Scenes: ``scenes/droplet.toml`` (R/d = 10, 4,200 particles) and ``scenes/duck_rain.toml``
(6,945 particles and 7,296 wall particles). Each variant is warmed up (compilation) and then
timed in interleaved repeats of ``--steps`` steps; the table gives the median ms per step,
the surface-tension passes' share and the ratio to the run without surface tension. The
variants see the same particles but take their own time steps, so the ratio is per step.
Writes ``benchmarks/results/surface_tension_cost.{md,json}``.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numba

sys.path.insert(0, str(Path(__file__).parent))
from _common import (finish_machine, machine_info, machine_md,  # noqa: E402
                     md_table, median, write_results)

from sphsolid import api  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ST_PASSES = ("surface_normal", "surface_curvature", "surface_tension")


def variant(path, model):
    scene = api.load_scene(path)
    ph = scene.physics
    if model is None:
        mats = tuple(dataclasses.replace(m, surface_tension=0.0) for m in scene.materials)
        scene = dataclasses.replace(scene, materials=mats,
                                    physics=dataclasses.replace(ph, surface_tension=None))
    else:
        st = dataclasses.replace(ph.surface_tension, model=model,
                                 pairs=() if model == "mueller2003" else ph.surface_tension.pairs)
        scene = dataclasses.replace(scene, physics=dataclasses.replace(ph, surface_tension=st))
    sim = api.simulation(scene)
    sim.t_next_frame = 1e9
    for _ in range(5):  # compile / load the cache
        sim.step()
    return sim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenes", nargs="+", default=["droplet", "duck_rain"])
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    numba.set_num_threads(args.threads)
    info = machine_info(args.threads)
    models = {"none": None, "paper_eq10": "paper_eq10", "mueller2003": "mueller2003"}
    results = {}
    rows = []
    for name in args.scenes:
        path = ROOT / "scenes" / f"{name}.toml"
        sims = {k: variant(path, m) for k, m in models.items()}
        times = {k: [] for k in sims}
        st_share = {k: [] for k in sims}
        for _ in range(args.repeats):
            for k, sim in sims.items():  # interleaved, so drifts in load hit all alike
                before = dict(sim.timers)
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    sim.step()
                dt = time.perf_counter() - t0
                times[k].append(1e3 * dt / args.steps)
                st = sum(sim.timers[p] - before[p] for p in ST_PASSES if p in sim.timers)
                st_share[k].append(st / dt)
        base = median(times["none"])
        results[name] = {}
        for k in sims:
            ms = median(times[k])
            n = sims[k].state.n - sims[k].state.n_boundary
            results[name][k] = {"ms_per_step": ms, "runs_ms": times[k],
                                "surface_tension_share": median(st_share[k]),
                                "ratio_to_none": ms / base, "moving_particles": n}
            rows.append([name, k, n, f"{ms:.2f}", ", ".join(f"{t:.2f}" for t in times[k]),
                         f"{100 * median(st_share[k]):.0f}%", f"{ms / base:.2f}"])
    info = finish_machine(info)
    md = ["# Surface tension: cost per step", "",
          f"`python benchmarks/surface_tension_cost.py --threads {args.threads} --steps "
          f"{args.steps} --repeats {args.repeats}`; interleaved repeats in one process.", ""]
    md += md_table(["scene", "surface tension", "moving particles", "ms/step (median)",
                    "runs", "share of the step", "ratio to none"], rows)
    md += [""] + machine_md(info)
    write_results("surface_tension_cost", {"machine": info, "results": results},
                  "\n".join(md) + "\n", args.out)
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
