"""How far the pair loops are from what this machine's loads allow: each neighbour-list pass
of the duck scenes beside a twin that makes the same loads and no arithmetic.

    python benchmarks/pair_floor.py             # both duck scenes, 1 and 2 threads
    python benchmarks/pair_floor.py --quick     # seconds-long smoke run (d = 2 cm)

Every pass that walks the neighbour lists reads, for each pair, some fields of the
neighbour j through its index: a gather. The twins here walk the same lists of the same
state, split between threads as the passes do (``row_blocks``), and add up the same
fields of j that the real loop loads: the superset filter x, y, z of every superset pair;
the number density x, y, z and volume (the standard density the mass too); the fused
pressure + artificial-viscosity pass x, y, z, the velocity, mass, density, volume and
pressure. They are compiled with their pass's flags (``PAIR_FASTMATH``, none for the
filter), so LLVM vectorizes them the same way (SIMD gathers). A twin's time is what that pass would
cost if all its arithmetic (the distance, the square root, the kernel, the forces) were
free: a floor for this list design on this machine, not a target.

Method: the scene is warmed up as in ``paper_table.py`` (the stream until the tap is
empty), then at each thread count ``--frames`` frames are advanced (the medians of their
time per pass, steps per frame and time per frame) and, with the positions held, each pair
pass and its twin are called in
alternation ``--repeats`` times (medians). The floor of a step is the frame's measured
step with each pair pass's in-frame time scaled by twin / held pass; the superset
searches (a share of the neighbour pass, every few steps) and the other passes stay as
measured. The floor per
frame is that times the frame's steps.

Writes ``benchmarks/results/pair_floor.{md,json}``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit, prange

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402
import paper_table as PT  # noqa: E402

from sphsolid.kernels import PAIR_FASTMATH  # noqa: E402
from sphsolid.neighbors.cell_list import row_blocks  # noqa: E402
from sphsolid.physics.density import NUMBER_DENSITY  # noqa: E402

#: the targets of issue 6 on this 2-core machine, s per frame at 2 threads
TARGET_S_PER_FRAME = {"duck_stream": 0.5, "duck_sink": 2.0}

#: gathered values per pair in each twin (see the module doc)
GATHERS = {"filter": 3, "density": 4, "density_standard": 5, "fused": 10}


# The twins split their rows between threads as the passes do (``row_blocks``: near-equal
# pair counts per thread; a plain prange over rows gave one thread 59% of duck_stream's
# pairs, found in review, session 14) and are compiled with their pass's flags (the
# superset filter has no fastmath).


@njit(cache=True, parallel=True)
def twin_filter(x, sstart, sindex, blocks, out):
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            s = 0.0
            for k in range(sstart[q], sstart[q + 1]):
                j = np.uint32(sindex[k])
                s += x[j, 0] + x[j, 1] + x[j, 2]
            out[q] = s


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def twin_density(x, volume, start, index, blocks, out):
    """The number density's loads (Eq. (5) reads no neighbour mass: LLVM drops the
    ``mass[j]`` load of ``physics.density``'s loop there, which the assembly shows)."""
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            s = 0.0
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])
                s += x[j, 0] + x[j, 1] + x[j, 2] + volume[j]
            out[q] = s


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def twin_density_standard(x, volume, mass, start, index, blocks, out):
    """The standard density's loads (Eq. (1): the neighbour's mass too)."""
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            s = 0.0
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])
                s += x[j, 0] + x[j, 1] + x[j, 2] + volume[j] + mass[j]
            out[q] = s


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def twin_fused(x, v, mass, density, volume, pressure, start, index, blocks, out):
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            s = 0.0
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])
                s += (x[j, 0] + x[j, 1] + x[j, 2] + v[j, 0] + v[j, 1] + v[j, 2] + mass[j]
                      + density[j] + volume[j] + pressure[j])
            out[q] = s


def _pass(sim, name):
    return next((p for p in sim.passes if p.name == name), None)


def frame_costs(sim) -> dict:
    """Advance one frame: its wall time, steps and ms per step by pass."""
    fps = sim.scene.simulation.fps
    before, steps0 = dict(sim.timers), sim.steps
    k = round(sim.t * fps)
    t0 = time.perf_counter()
    sim.advance_to((k + 1) / fps)
    wall = time.perf_counter() - t0
    steps = sim.steps - steps0
    return {"wall_s": wall, "steps": steps,
            "ms_per_step": {p: 1e3 * (sim.timers[p] - before[p]) / steps for p in sim.timers}}


def frames_costs(sim, frames: int) -> dict:
    """``frames`` frames, one after another: each frame's record, and their medians."""
    each = [frame_costs(sim) for _ in range(frames)]
    return {"wall_s": C.median([f["wall_s"] for f in each]),
            "steps": C.median([f["steps"] for f in each]),
            "ms_per_step": {p: C.median([f["ms_per_step"][p] for f in each])
                            for p in each[0]["ms_per_step"]},
            "frames": each}


def held_costs(sim, repeats: int) -> dict:
    """Each pair pass and its twin at the current positions, alternating: medians [ms]."""
    s = sim.state
    nb, n = s.n_boundary, s.n
    nbrs = _pass(sim, "neighbors")
    dens = _pass(sim, "density")
    fused = _pass(sim, "pressure_and_artificial_viscosity")
    nbrs.run(sim)  # lists of these positions
    cells = sim.cells
    sstart, sindex = cells._sstart, cells._sindex
    start, index = sim.start, sim.index
    out = np.empty(n - nb)
    sblocks, blocks = row_blocks(sstart), row_blocks(start)
    if dens.model == NUMBER_DENSITY:
        density_twin = lambda: twin_density(s.x, s.volume, start, index, blocks, out)  # noqa: E731
    else:
        density_twin = lambda: twin_density_standard(  # noqa: E731
            s.x, s.volume, s.mass, start, index, blocks, out)
    calls = {
        "neighbors": lambda: nbrs.run(sim),
        "twin_filter": lambda: twin_filter(s.x, sstart, sindex, sblocks, out),
        "density": lambda: dens.run(sim),
        "twin_density": density_twin,
        "pressure_and_artificial_viscosity": lambda: fused.run(sim),
        "twin_fused": lambda: twin_fused(s.x, s.v, s.mass, s.density, s.volume, s.pressure,
                                         start, index, blocks, out),
    }
    for f in calls.values():  # compile or load, warm the caches
        f()
    times = {k: [] for k in calls}
    for _ in range(repeats):
        for k, f in calls.items():
            t0 = time.perf_counter()
            f()
            times[k].append(1e3 * (time.perf_counter() - t0))
    return {"median_ms": {k: C.median(v) for k, v in times.items()}, "all_ms": times,
            "pairs": int(start[-1]), "superset_pairs": int(sstart[-1]), "rows": n - nb,
            "density_gathers": GATHERS["density" if dens.model == NUMBER_DENSITY
                                       else "density_standard"]}


def measure(name: str, overrides, threads_list, repeats: int, warmup: str,
            frames: int = 3) -> dict:
    import numba

    sim, _, w_frames, warm_wall = PT.prepare(name, overrides, max(threads_list), warmup)
    if _pass(sim, "pressure_and_artificial_viscosity") is None or sim.cells.skin <= 0.0:
        raise SystemExit(f"{name}: needs the fused pressure pass and a neighbour skin")
    out = {"scene": f"scenes/{name}.toml", "overrides": list(overrides),
           "warmup_frames": w_frames, "warmup_wall_s": warm_wall,
           "moving_particles": sim.state.n - sim.state.n_boundary,
           "wall_particles": sim.state.n_boundary, "by_threads": {}}
    for t in threads_list:
        numba.set_num_threads(t)
        frame = frames_costs(sim, frames)
        held = held_costs(sim, repeats)
        m = held["median_ms"]
        ps = frame["ms_per_step"]
        step = sum(ps.values())
        # the superset searches: the frame's neighbour pass less a list build at held
        # positions (a filter, or a filter and a patch), at least 0
        search = max(ps["neighbors"] - m["neighbors"], 0.0)
        pair = {"neighbors": (m["neighbors"], m["twin_filter"], held["superset_pairs"],
                              GATHERS["filter"]),
                "density": (m["density"], m["twin_density"], held["pairs"],
                            held["density_gathers"]),
                "pressure_and_artificial_viscosity": (
                    m["pressure_and_artificial_viscosity"], m["twin_fused"], held["pairs"],
                    GATHERS["fused"])}
        # each pair pass's in-frame time replaced by its twin's share of it: in-frame x
        # twin / held (the neighbour pass's list build only, its searches kept). Before
        # (found in review, session 14) the held time less the twin's was taken off the
        # in-frame step, which took off more than a pass's in-frame time where the held
        # call ran slower than in the frame.
        in_frame = {"neighbors": ps["neighbors"] - search, "density": ps["density"],
                    "pressure_and_artificial_viscosity":
                        ps["pressure_and_artificial_viscosity"]}
        floor_step = step - sum(in_frame[p] * (1.0 - twin / real)
                                for p, (real, twin, _, _) in pair.items())
        spf = frame["steps"]
        rows = {}
        for p, (real, twin, npairs, g) in pair.items():
            rows[p] = {"measured_ms": real, "twin_ms": twin, "ratio": real / twin,
                       "pairs_walked": npairs, "gathers_per_pair": g,
                       "ns_per_pair_cpu": 1e6 * real * t / npairs,
                       "twin_ns_per_gathered_value_cpu": 1e6 * twin * t / (npairs * g)}
        out["by_threads"][t] = {
            "frame": frame, "held": held, "passes": rows, "search_ms_per_step": search,
            "step_ms": step, "floor_step_ms": floor_step, "steps_per_frame": spf,
            "s_per_frame": frame["wall_s"], "floor_s_per_frame": 1e-3 * floor_step * spf,
            "target_s_per_frame": TARGET_S_PER_FRAME.get(name),
        }
    return out


def render(res: dict) -> str:
    L = ["# Pair loops against a gather-only floor", ""] + C.machine_md(res["machine"]) + [""]
    L += [f"Warm-up as in `paper_table.py`; then per thread count {res.get('frames', 1)} "
          f"frame(s) advanced (medians of their time per pass, steps per frame and time per "
          f"frame) and, at held positions, each pair pass and "
          f"its gather-only twin called in alternation, medians of {res['repeats']}. "
          f"Twin = the same neighbour lists, the same fields of j loaded, no arithmetic "
          f"(`benchmarks/pair_floor.py`; the twins split rows between threads as the passes "
          f"do). Floor step = the frame's step with each pair pass's in-frame time scaled by "
          f"twin / held pass; superset searches and the other passes as measured. "
          f"Times in ms per step unless marked; ns figures are CPU time (wall × threads).", ""]
    for name, sc in res["scenes"].items():
        L += [f"## {name} ({sc['moving_particles']:,} moving + {sc['wall_particles']:,} wall "
              f"particles)", ""]
        rows = []
        for t, b in sc["by_threads"].items():
            for p, r in b["passes"].items():
                rows.append([t, p, r["measured_ms"], r["twin_ms"], r["ratio"],
                             f"{r['pairs_walked']:,}", r["gathers_per_pair"],
                             r["ns_per_pair_cpu"], r["twin_ns_per_gathered_value_cpu"]])
        L += C.md_table(["threads", "pass", "measured", "twin", "measured / twin",
                         "pairs walked", "values gathered per pair", "ns per pair",
                         "twin: ns per gathered value"], rows) + [""]
        rows = []
        for t, b in sc["by_threads"].items():
            rows.append([t, b["steps_per_frame"], b["step_ms"], b["search_ms_per_step"],
                         b["floor_step_ms"], b["s_per_frame"], b["floor_s_per_frame"],
                         b["target_s_per_frame"]])
        L += C.md_table(["threads", "steps per frame", "step (measured)",
                         "of which superset searches", "step (floor)", "s per frame (measured)",
                         "s per frame (floor)", "target s per frame (2 threads)"], rows) + [""]
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    PT.add_held_state_args(ap, 25)
    ap.add_argument("--frames", type=int, default=3,
                    help="frames timed per thread count (medians; default 3)")
    args = ap.parse_args(argv)
    repeats, overrides, warmup = PT.held_state_settings(args, 25)
    info = C.machine_info(max(args.threads))
    res = {"study": "pair_floor", "quick": args.quick, "repeats": repeats,
           "frames": args.frames, "scenes": {}}
    for name in args.scenes:
        print(f"[pair_floor] {name}: warm-up ({warmup}) ...", flush=True)
        res["scenes"][name] = measure(name, overrides, args.threads, repeats, warmup,
                                      args.frames)
    return C.publish(res, info, render, "pair_floor", args.quick, args.name, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
