"""Would computing each pair once pay? The density pass over half lists (each pair of moving
particles once, its kernel value added to both) beside the shipped full-list pass.

    python benchmarks/half_pairs.py             # both duck scenes, 1 and 2 threads
    python benchmarks/half_pairs.py --quick     # seconds-long smoke run (d = 2 cm)

The shipped pair loops visit every pair twice, once from each side, and add only to the
row's own particle: each row's sum is made by one thread in its own order, so the results
do not depend on the thread count, and LLVM vectorizes the loop (SIMD gathers,
``kernels.PAIR_FASTMATH``). The textbook alternative visits a pair once and adds to both
particles. Done in parallel, the second addition races with the thread that owns the
other particle, and a thread-count-independent result needs a split of the rows that does
not depend on the thread count. This probe takes the cheapest such design: ``K`` fixed
blocks of consecutive rows (``neighbors.row_blocks(start, K)``, any thread count); within a
block a pair of its own particles is visited once (j > i, added to both: the block owns
both), every other pair (a wall, or a particle of another block) from its own row as now.
Each particle then gets its sum in a fixed order for a given K. The half loop's scatter
(``acc[j] += w``) stops LLVM's vectorizer, so the loop is split in two per row: the
one-sided entries (vectorized as shipped) and the half entries (scalar).

Measured: the number-density model (the duck scenes' own, paper Eq. (5)) at the
positions of ``paper_table.py``'s warm-up, each pass called in alternation ``--repeats``
times (medians), after a check that both give the same densities to 1e-12.

Writes ``benchmarks/results/half_pairs.{md,json}``.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit, prange

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402
import paper_table as PT  # noqa: E402

from sphsolid.kernels import PAIR_FASTMATH, w  # noqa: E402
from sphsolid.neighbors.cell_list import row_blocks  # noqa: E402
from sphsolid.physics.density import NUMBER_DENSITY, _density_rows  # noqa: E402


@njit(cache=True)
def split_lists(nb, start, index, blocks, ostart, oidx, hstart, hidx):
    """Row q's one-sided entries (walls, other blocks' particles) to ``oidx[ostart[q]:]``,
    its half entries (its block's particles j >= i, itself included) to ``hidx[hstart[q]:]``;
    the pairs j < i of its own block are the other row's. Returns both counts."""
    no = 0
    nh = 0
    for b in range(blocks.shape[0] - 1):
        lo = nb + blocks[b]
        hi = nb + blocks[b + 1]
        for q in range(blocks[b], blocks[b + 1]):
            i = nb + q
            ostart[q] = no
            hstart[q] = nh
            for k in range(start[q], start[q + 1]):
                j = index[k]
                if j < lo or j >= hi:  # a wall (j < nb <= lo) or another block's particle
                    oidx[no] = j
                    no += 1
                elif j >= i:
                    hidx[nh] = j
                    nh += 1
    m = start.shape[0] - 1
    ostart[m] = no
    hstart[m] = nh
    return no, nh


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def half_density(kid, H, nb, x, mass, rest_density, volume, ostart, oidx, hstart, hidx,
                 blocks, acc, density):
    """Eq. (5) with walls, as ``density._density_rows`` (NUMBER_DENSITY), over the split
    lists: ``acc[i]`` collects what the rows before i in its block added to it."""
    for b in prange(blocks.shape[0] - 1):
        for q in range(blocks[b], blocks[b + 1]):
            acc[nb + q] = 0.0
        for q in range(blocks[b], blocks[b + 1]):
            i = nb + q
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            s_dyn = 0.0
            s_wall = 0.0
            for k in range(ostart[q], ostart[q + 1]):
                j = np.uint32(oidx[k])
                ex = xi - x[j, 0]
                ey = yi - x[j, 1]
                ez = zi - x[j, 2]
                wij = w(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
                wall = j < nb
                vj = volume[j]
                s_wall += vj * wij if wall else 0.0
                s_dyn += 0.0 if wall else wij
            for k in range(hstart[q], hstart[q + 1]):
                j = np.uint32(hidx[k])
                ex = xi - x[j, 0]
                ey = yi - x[j, 1]
                ez = zi - x[j, 2]
                wij = w(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
                s_dyn += wij
                acc[j] += 0.0 if j == i else wij
            s_dyn += acc[i]
            rho = mass[i] * s_dyn + rest_density[i] * s_wall
            density[i] = rho
            volume[i] = mass[i] / rho


def measure(name: str, overrides, threads_list, blocks_list, repeats: int, warmup: str):
    import numba

    sim, _, w_frames, warm_wall = PT.prepare(name, overrides, max(threads_list), warmup)
    model = next(p.model for p in sim.passes if p.name == "density")
    if model != NUMBER_DENSITY:
        raise SystemExit(f"{name}: the probe has the number-density model only")
    s = sim.state
    nb = s.n_boundary
    start, index = sim.start.copy(), sim.index.copy()
    m = start.shape[0] - 1
    kid, H = sim.kernels.value, sim.H
    vol0, rho0 = s.volume.copy(), s.density.copy()
    res = {"moving": int(m), "walls": int(nb), "pairs": int(index.shape[0]),
           "wall_pairs": int(np.sum(index < nb)), "warmup_frames": w_frames,
           "warmup_wall_s": warm_wall, "rows": []}
    for K in blocks_list:
        blocks = row_blocks(start, K)
        ostart, hstart = np.zeros(m + 1, np.int64), np.zeros(m + 1, np.int64)
        oidx, hidx = np.empty(index.shape[0], np.int32), np.empty(index.shape[0], np.int32)
        no, nh = split_lists(nb, start, index, blocks, ostart, oidx, hstart, hidx)
        acc = np.zeros(s.x.shape[0])
        for threads in threads_list:
            numba.set_num_threads(threads)
            full_blocks = row_blocks(start)
            ta, tb = [], []
            for r in range(repeats + 1):  # the first pair of calls compiles or loads
                va, ra = vol0.copy(), rho0.copy()
                t0 = time.perf_counter()
                _density_rows(model, kid, H, nb, s.x, s.mass, s.rest_density, va, start, index,
                              full_blocks, ra)
                t1 = time.perf_counter()
                vb, rb = vol0.copy(), rho0.copy()
                half_density(kid, H, nb, s.x, s.mass, s.rest_density, vb, ostart, oidx[:no],
                             hstart, hidx[:nh], blocks, acc, rb)
                t2 = time.perf_counter()
                if r:
                    ta.append(t1 - t0)
                    tb.append(t2 - t1)
            diff = float(np.max(np.abs(rb[nb:] - ra[nb:]) / ra[nb:]))
            if not diff < 1e-12:
                raise SystemExit(f"{name}: the half-list density differs by {diff:.2e}")
            full, half = C.median(ta), C.median(tb)
            res["rows"].append({"blocks": K, "threads": threads, "one_sided": int(no),
                                "half": int(nh), "walked": int(no + nh),
                                "walked_share": (no + nh) / index.shape[0],
                                "full_ms": 1e3 * full, "half_ms": 1e3 * half,
                                "full_over_half": full / half, "max_rel_diff": diff})
    return res


def render(res: dict) -> str:
    L = ["# Half pair lists: each pair once, against the shipped full lists", ""]
    L += C.machine_md(res["machine"]) + [""]
    L += [f"The density pass (number density, paper Eq. (5)) at the positions after "
          f"`paper_table.py`'s warm-up, shipped (full lists, every pair from both sides, "
          f"vectorized) against K fixed blocks of rows with each pair of a block's own "
          f"particles visited once (`benchmarks/half_pairs.py`). Medians of "
          f"{res['repeats']} alternating calls; the densities agree to the maximum relative "
          f"difference shown. Full / half above 1 would mean the half lists pay.", ""]
    for name, r in res["scenes"].items():
        L += [f"## {name} ({r['moving']:,} moving + {r['walls']:,} wall particles; "
              f"{r['pairs']:,} list entries, {r['wall_pairs']:,} of them walls)", ""]
        rows = [[x["blocks"], x["threads"], x["one_sided"], x["half"],
                 x["walked_share"], x["full_ms"], x["half_ms"], x["full_over_half"],
                 x["max_rel_diff"]] for x in r["rows"]]
        L += C.md_table(["K blocks", "threads", "one-sided entries", "half entries",
                         "entries walked / full", "full, ms", "half, ms", "full / half",
                         "max rel. difference"], rows) + [""]
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    PT.add_held_state_args(ap, 31)
    ap.add_argument("--blocks", nargs="+", type=int, default=[2, 4, 8],
                    help="fixed block counts K (default 2 4 8)")
    args = ap.parse_args(argv)
    repeats, overrides, warmup = PT.held_state_settings(args, 31)
    info = C.machine_info(max(args.threads))
    res = {"study": "half_pairs", "quick": args.quick, "repeats": repeats, "scenes": {}}
    for name in args.scenes:
        print(f"[half_pairs] {name}: warm-up ({warmup}) ...", flush=True)
        res["scenes"][name] = measure(name, overrides, args.threads, args.blocks, repeats,
                                      warmup)
    return C.publish(res, info, render, "half_pairs", args.quick, args.name, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
