"""The paper's timing table: seconds per frame on its two duck scenes, next to its figures.

    python benchmarks/paper_table.py                 # full: shipped scenes, 2 threads
    python benchmarks/paper_table.py --quick         # seconds-long smoke run (d = 2 cm)
    python benchmarks/paper_table.py --variant cfl06 # and side by side at CFL 0.6
    python benchmarks/paper_table.py --variant dfsph # and side by side with DFSPH
    python benchmarks/paper_table.py --variant surface_tension  # the stream with sigma
    python benchmarks/paper_table.py --ab simulation.cell_order=false --name paper_table_ab
                                                     # and side by side with a setting

For ``scenes/duck_stream.toml`` (about 8,000 particles once the tap has emitted its budget)
and ``scenes/duck_sink.toml`` (about 22,900 particles) at the shipped accuracy, the scene is
advanced through a warm-up (Numba compilation, a flow under way; for the stream, by default
until the emitter has emitted all its water), then ``--repeats`` consecutive windows of
``--frames`` frames each are timed. Each window gives seconds per frame at the scene's 30
fps, steps per frame, microseconds per particle-step and seconds per pass (from
``Simulation.timers``); the table reports the window with the median seconds per frame,
every column and the passes from that one window (``--from-json FILE`` redoes the table of
a results file that way). The paper (hardware and frame rate unknown) reports 1.8 s per
frame for the stream and 6.5 s for the glass-box scenes.

``--ab KEY=VALUE`` builds each scene twice, as given (A) and with that override too (B),
warms both up alike and times them in alternate windows over the same simulated times;
the B / A ratio per window pair measures the one change.

``--variant NAME`` runs one of the table's fixed variants (:data:`VARIANTS`), each written
under its own name: ``cfl06`` is the shipped table side by side with
``simulation.time_step.cfl=0.6`` (``paper_table_cfl06``); ``dfsph`` the same with the
implicit pressure, ``physics.pressure.model="dfsph"`` (``paper_table_dfsph``, its
iterations per step in the side-by-side table); ``surface_tension`` is
duck_stream with water's surface tension and the paper's model, the like-for-like row of
the paper's stream (``paper_table_surface_tension``).

Writes ``benchmarks/results/paper_table.{md,json}`` (``paper_table_VARIANT`` with
``--variant``, ``paper_table_quick`` with ``--quick``).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

SCENE_NAMES = ("duck_stream", "duck_sink")

#: the fixed variants of the table: what each adds to the command line (result file
#: ``paper_table_NAME``)
VARIANTS = {
    "cfl06": {"ab": ["simulation.time_step.cfl=0.6"]},
    "dfsph": {"ab": ['physics.pressure.model="dfsph"']},
    "surface_tension": {"scenes": ["duck_stream"],
                        "set": ["materials[0].surface_tension=0.0728",
                                'physics.surface_tension.model="paper_eq10"']},
}


def emission_end(sim) -> float:
    """Simulated time at which every emitter has used up its particle budget (0 if none)."""
    t_end = 0.0
    for em in sim.asm.emitters:
        per_layer = len(em.disc)
        layers = em.spec.max_particles // per_layer
        t = em.spec.start + max(layers - 1, 0) * em.period
        t_end = max(t_end, min(t, em.spec.stop))
    return t_end


def prepare(name: str, overrides, threads: int, warmup: str):
    """The scene built and advanced through its warm-up: (sim, frames done, warm-up frames,
    warm-up wall seconds)."""
    import numba

    from sphsolid import api

    numba.set_num_threads(threads)
    t0 = time.perf_counter()
    sim = api.simulation(C.SCENES / f"{name}.toml", list(overrides))
    fps = sim.scene.simulation.fps
    if warmup == "auto":
        # until the tap has emitted everything (the stream's full particle count), then one
        # frame more; scenes without emitters: 3 frames (the duck meets the water)
        w_frames = math.ceil(emission_end(sim) * fps - 1e-9) + 1 if sim.asm.emitters else 3
    else:
        w_frames = int(warmup)
    for k in range(1, w_frames + 1):
        sim.advance_to(k / fps)
    return sim, w_frames, w_frames, time.perf_counter() - t0


def time_window(sim, k: int, frames: int) -> dict:
    """Time frames k+1 .. k+frames (the simulation is at frame k)."""
    fps = sim.scene.simulation.fps
    before = dict(sim.timers)
    co0 = sim.cell_order_seconds
    steps0, n0 = sim.steps, sim.state.n - sim.state.n_boundary
    solves = [p for p in sim.passes if hasattr(p, "iterations")]  # implicit solves
    its0 = [len(p.iterations) for p in solves]
    probe = C.speed_probe()  # the machine's phase just before this window
    tw = time.perf_counter()
    nstep_particles = 0
    for f in range(1, frames + 1):
        s_before = sim.steps
        sim.advance_to((k + f) / fps)
        nstep_particles += (sim.steps - s_before) * (sim.state.n - sim.state.n_boundary)
    wall = time.perf_counter() - tw
    steps = sim.steps - steps0
    n1 = sim.state.n - sim.state.n_boundary
    return {
        "t_start": k / fps, "t_end": (k + frames) / fps, "wall_s": wall,
        "steps": steps, "moving_particles_start": n0, "moving_particles_end": n1,
        "s_per_frame": wall / frames, "steps_per_frame": steps / frames,
        "ms_per_step": 1e3 * wall / max(steps, 1), "probe_ms": probe,
        # particle count can grow inside a frame (emitter): use the end-of-frame count
        "us_per_particle_step": 1e6 * wall / max(nstep_particles, 1),
        "iterations_per_step": {p.name: sum(p.iterations[i0:]) / max(steps, 1)
                                for p, i0 in zip(solves, its0)},
        "s_per_pass": {**{p: sim.timers[p] - before[p] for p in sim.timers},
                       "cell_order (frame start)": sim.cell_order_seconds - co0},
    }


def median_window(windows: list, frames: int) -> tuple[dict, dict]:
    """The columns and the per-pass seconds per frame of the window with the median seconds
    per frame (the lower middle for an even count), all from that one window, so that a
    row's ms per step, steps per frame and s per frame agree with each other (a median per
    column could take each from another window)."""
    order = sorted(range(len(windows)), key=lambda i: windows[i]["s_per_frame"])
    w = windows[order[(len(order) - 1) // 2]]
    cols = {key: w[key] for key in ("s_per_frame", "steps_per_frame", "ms_per_step",
                                    "us_per_particle_step")}
    cols["window"] = windows.index(w)
    cols["iterations_per_step"] = w.get("iterations_per_step", {})
    return cols, {p: v / frames for p, v in w["s_per_pass"].items()}


def summarize(name: str, sim, overrides, frames: int, w_frames: int, warm_wall: float,
              windows: list) -> dict:
    import numba

    med, pass_med = median_window(windows, frames)
    paper = C.PAPER_S_PER_FRAME[name]
    path = C.SCENES / f"{name}.toml"
    return {
        "scene": str(path.relative_to(C.ROOT)), "overrides": list(overrides),
        "fps": sim.scene.simulation.fps,
        "threads": numba.get_num_threads(), "warmup_frames": w_frames,
        "warmup_wall_s": warm_wall, "frames_per_window": frames, "repeats": len(windows),
        "moving_particles": sim.state.n - sim.state.n_boundary,
        "wall_particles": sim.state.n_boundary, "passes": sim.pass_names,
        "median": med, "s_per_frame_per_pass_median": pass_med, "windows": windows,
        "paper_s_per_frame": paper, "ratio_to_paper": med["s_per_frame"] / paper,
    }


def measure_scene(name: str, overrides, threads: int, frames: int, repeats: int,
                  warmup: str) -> dict:
    sim, k, w_frames, warm_wall = prepare(name, overrides, threads, warmup)
    windows = []
    for _ in range(repeats):
        windows.append(time_window(sim, k, frames))
        k += frames
    return summarize(name, sim, overrides, frames, w_frames, warm_wall, windows)


def measure_ab(name: str, overrides, ab: list, threads: int, frames: int, repeats: int,
               warmup: str) -> tuple[dict, dict, list]:
    """The scene as given (A) and with the ``ab`` overrides too (B), side by side in one
    process: both warmed up, then windows A, B, A, B, ... over the same simulated times.
    Returns (A, B, the B / A ratio of seconds per frame per window pair)."""
    sa, ka, wa, wwa = prepare(name, overrides, threads, warmup)
    sb, kb, wb, wwb = prepare(name, list(overrides) + list(ab), threads, warmup)
    win_a, win_b = [], []
    for _ in range(repeats):
        win_a.append(time_window(sa, ka, frames))
        win_b.append(time_window(sb, kb, frames))
        ka += frames
        kb += frames
    ratios = [b["s_per_frame"] / a["s_per_frame"] for a, b in zip(win_a, win_b)]
    return (summarize(name, sa, overrides, frames, wa, wwa, win_a),
            summarize(name, sb, list(overrides) + list(ab), frames, wb, wwb, win_b), ratios)


def render(res: dict) -> str:
    L = ["# Paper timing table: seconds per frame on the duck scenes", ""]
    L += C.machine_md(res["machine"]) + [""]
    L += [f"The median of {res['repeats']} windows of {res['frames']} frames each (every column "
          f"and the passes from that one window), after a warm-up; "
          f"{res['threads']} Numba threads; the scenes' own 30 fps. The paper's figures are on "
          f"unknown hardware at an unknown frame rate.", ""]
    rows = []
    for name, r in res["scenes"].items():
        m = r["median"]
        rows.append([name, f"{r['moving_particles']:,}", f"{r['wall_particles']:,}",
                     m["s_per_frame"], m["steps_per_frame"], m["ms_per_step"],
                     m["us_per_particle_step"], r["paper_s_per_frame"], r["ratio_to_paper"]])
    L += C.md_table(["scene", "moving particles", "wall particles", "s per frame (30 fps)",
                     "steps per frame", "ms per step", "µs per particle-step",
                     "paper s per frame", "ours / paper"], rows)
    for name, r in res["scenes"].items():
        total = sum(r["s_per_frame_per_pass_median"].values()) or 1.0
        L += ["", f"## {name}: seconds per frame by pass (warm-up {r['warmup_frames']} frames, "
                  f"{r['warmup_wall_s']:.0f} s wall)", ""]
        L += C.md_table(["pass", "s per frame", "share"],
                        [[p, v, f"{100 * v / total:.0f}%"]
                         for p, v in r["s_per_frame_per_pass_median"].items()])
        spread = [f"{w['s_per_frame']:.3g}" + (f" (probe {w['probe_ms']:.2f} ms)"
                                                if w.get("probe_ms") else "")
                  for w in r["windows"]]
        L += ["", f"Windows (s per frame): {', '.join(spread)}"]
    if res.get("overrides"):
        L += ["", f"Overrides: {res['overrides']} (not the shipped accuracy)."]
    if res.get("ab"):
        L += ["", f"## Side by side: as above (A) and with {res['ab']} (B)", "",
              "Both simulations in this process, warmed up alike, then timed in alternate "
              "windows over the same simulated times (A, B, A, B, ...).", ""]
        rows = []
        for name, r in res["ab_scenes"].items():
            a, b = res["scenes"][name]["median"], r["median"]
            its = "; ".join(f"{k.replace('_', ' ')} {v:.2f}"
                            for k, v in b.get("iterations_per_step", {}).items()) or "-"
            rows.append([name, a["s_per_frame"], b["s_per_frame"], a["steps_per_frame"],
                         b["steps_per_frame"], its, C.median(r["ratios"]),
                         ", ".join(f"{x:.3f}" for x in r["ratios"])])
        L += C.md_table(["scene", "A s per frame", "B s per frame", "A steps per frame",
                         "B steps per frame", "B iterations per step", "B / A (median)",
                         "B / A per window pair"], rows)
        for name, r in res["ab_scenes"].items():
            total = sum(r["s_per_frame_per_pass_median"].values()) or 1.0
            L += ["", f"### {name} (B): seconds per frame by pass", ""]
            L += C.md_table(["pass", "s per frame", "share"],
                            [[p, v, f"{100 * v / total:.0f}%"]
                             for p, v in r["s_per_frame_per_pass_median"].items()])
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--frames", type=int, default=3, help="frames per timed window")
    ap.add_argument("--repeats", type=int, default=3, help="timed windows (median is reported)")
    ap.add_argument("--warmup", default="auto",
                    help="frames before timing, or 'auto' (stream: until all water is emitted; "
                         "sink: 3 frames)")
    ap.add_argument("--scenes", nargs="+", default=list(SCENE_NAMES), choices=SCENE_NAMES)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override for every scene (changes the accuracy: reported)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: d = 2 cm, 1-frame windows, 2 warm-up frames")
    ap.add_argument("--ab", action="append", default=[], metavar="KEY=VALUE",
                    help="also time each scene with this override too, side by side in this "
                         "run (alternate windows), and report the ratio")
    ap.add_argument("--variant", choices=sorted(VARIANTS),
                    help="one of the table's fixed variants, written as paper_table_VARIANT")
    ap.add_argument("--out", default=None, help="results folder (default benchmarks/results)")
    ap.add_argument("--name", default=None,
                    help="result file stem (default paper_table, paper_table_VARIANT, "
                         "paper_table_quick)")
    ap.add_argument("--from-json", default=None, metavar="FILE",
                    help="no timing: redo the table of a results JSON from its windows")
    args = ap.parse_args(argv)
    if args.from_json:
        return retable(Path(args.from_json), args.out)
    if args.variant:
        v = VARIANTS[args.variant]
        args.scenes = v.get("scenes", args.scenes)
        args.set = args.set + v.get("set", [])
        args.ab = args.ab + v.get("ab", [])
    if args.quick:
        args.set = args.set + ["simulation.particle_spacing=0.02"]
        args.frames, args.warmup = 1, "2"
    args.name = args.name or ("paper_table_quick" if args.quick else
                              f"paper_table_{args.variant}" if args.variant else "paper_table")
    info = C.machine_info(args.threads)
    scenes, ab_scenes = {}, {}
    for name in args.scenes:
        print(f"[paper_table] {name} ...", flush=True)
        if args.ab:
            scenes[name], ab_scenes[name], ratios = measure_ab(
                name, args.set, args.ab, args.threads, args.frames, args.repeats, args.warmup)
            ab_scenes[name]["ratios"] = ratios
            print(f"[paper_table] {name}: B / A = {C.median(ratios):.3f} per frame "
                  f"({', '.join(f'{x:.3f}' for x in ratios)})", flush=True)
        else:
            scenes[name] = measure_scene(name, args.set, args.threads, args.frames,
                                         args.repeats, args.warmup)
        m = scenes[name]["median"]
        print(f"[paper_table] {name}: {m['s_per_frame']:.3f} s/frame, "
              f"{m['steps_per_frame']:.0f} steps/frame, {m['us_per_particle_step']:.3f} "
              f"us/particle-step", flush=True)
    res = {"study": "paper_table", "quick": args.quick, "threads": args.threads,
           "frames": args.frames, "repeats": args.repeats, "overrides": args.set,
           "scenes": scenes, "machine": C.finish_machine(info)}
    if args.ab:
        res["ab"] = args.ab
        res["ab_scenes"] = ab_scenes
    md = render(res)
    out = C.write_results(args.name, res, md, args.out)
    print(md)
    print(f"\nwrote {out / args.name}.md and .json")
    return 0


def retable(path: Path, out=None) -> int:
    """Rewrite a results file's medians from its windows (:func:`median_window`) and its
    Markdown table; the windows, the machine record and everything else are kept."""
    import json

    res = json.loads(path.read_text(encoding="utf-8"))
    for group in ("scenes", "ab_scenes"):
        for r in res.get(group, {}).values():
            r["median"], r["s_per_frame_per_pass_median"] = median_window(
                r["windows"], r["frames_per_window"])
            r["ratio_to_paper"] = r["median"]["s_per_frame"] / r["paper_s_per_frame"]
    md = render(res)
    where = C.write_results(path.stem, res, md, out or path.parent)
    print(md)
    print(f"\nrewrote {where / path.stem}.md and .json from their windows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
