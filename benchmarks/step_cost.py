"""Cost of a step on a shipped scene: ms per step, us per particle-step, steps and seconds
per frame, and the per-pass breakdown. Medians over several repeats in one process.

    python benchmarks/step_cost.py scenes/dam_break.toml --threads 2 --steps 200 --repeats 5

Writes ``benchmarks/results/step_cost_<scene>.json`` and ``.md``. The scene is advanced
for ``--warmup`` simulated seconds first (compilation, and a flow that is under way), then
each repeat times ``--steps`` steps.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numba

from sphsolid.assemble import assemble
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation, versions


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--warmup", type=float, default=0.05, help="simulated seconds first")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--out", default=str(Path(__file__).parent / "results"))
    args = ap.parse_args(argv)

    numba.set_num_threads(args.threads)
    scene = load_scene(args.scene, args.set)
    sim = Simulation(scene, assemble(scene, args.scene))
    sim.refresh_fields()
    sim.advance_to(args.warmup)
    n_moving = sim.state.n - sim.state.n_boundary
    per_step, per_pass, dts = [], {p: [] for p in sim.timers}, []
    for _ in range(args.repeats):
        before = dict(sim.timers)
        sim.t_next_frame = float("inf")
        t0 = time.perf_counter()
        t_sim0 = sim.t
        for _ in range(args.steps):
            sim.step()
        wall = time.perf_counter() - t0
        per_step.append(wall / args.steps)
        dts.append((sim.t - t_sim0) / args.steps)
        for k in sim.timers:
            per_pass[k].append((sim.timers[k] - before[k]) / args.steps)
    ms = statistics.median(per_step) * 1e3
    dt = statistics.median(dts)
    fps = scene.simulation.fps
    steps_per_frame = (1.0 / fps) / dt
    res = {
        "scene": args.scene, "overrides": args.set, "threads": numba.get_num_threads(),
        "moving_particles": n_moving, "wall_particles": sim.state.n_boundary,
        "steps_timed": args.steps, "repeats": args.repeats,
        "ms_per_step_median": ms, "ms_per_step_all": [x * 1e3 for x in per_step],
        "us_per_particle_step": ms * 1e3 / n_moving,
        "dt_median_s": dt, "steps_per_frame": steps_per_frame, "fps": fps,
        "s_per_frame": steps_per_frame * ms / 1e3,
        "ms_per_pass_median": {k: statistics.median(v) * 1e3 for k, v in per_pass.items()},
        "versions": versions(),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"step_cost_{Path(args.scene).stem}"
    (out / f"{stem}.json").write_text(json.dumps(res, indent=2) + "\n")
    lines = [f"# Step cost: {args.scene} ({n_moving} moving + {sim.state.n_boundary} wall "
             f"particles, {res['threads']} threads)", "",
             "| quantity | value |", "|---|---|",
             f"| ms per step (median of {args.repeats} x {args.steps}) | {ms:.2f} |",
             f"| us per particle-step | {res['us_per_particle_step']:.3f} |",
             f"| dt (median) | {dt:.3e} s |",
             f"| steps per frame at {fps:g} fps | {steps_per_frame:.0f} |",
             f"| s per frame | {res['s_per_frame']:.2f} |", "",
             "| pass | ms per step | share |", "|---|---|---|"]
    total = sum(res["ms_per_pass_median"].values())
    for k, v in res["ms_per_pass_median"].items():
        lines.append(f"| {k} | {v:.2f} | {100 * v / total:.0f}% |")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
