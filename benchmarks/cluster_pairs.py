"""A design probe, print only: the density pass over cluster pairs instead of particle
neighbour lists.

Molecular-dynamics codes on CPUs (GROMACS's cluster-pair scheme) group particles into
spatial clusters of 4 and list pairs of clusters, so that a pair loop loads each
neighbour cluster's fields as contiguous vectors instead of gathering them one neighbour
at a time, at the price of computing every pair of two listed clusters, in range or not.
This probe measures whether that pays at SPH's small neighbourhoods (about 30 neighbours
at H = 2d): it clusters the particles of a restored state (cells of edge H, moving and wall
particles apart, each cell's group sorted by height and cut into fours, padded with
far-away dummies), lists the cluster pairs whose bounding boxes lie within H, and runs the
number density (Eq. (5) with the Akinci walls, as ``physics.density``) over them, against
the shipped pass on fresh lists of the same positions, at 1 and 2 threads. Printed: the
share of computed pairs that are in range, the list build, both passes (medians of
alternating calls) and the largest density difference. Session 14 on duck_stream at
t = 2.5 s: 18.6% of the computed pairs are in range, and the pass runs at 0.19-0.20x of the
shipped speed (``benchmarks/README.md``).

    sphsolid run scenes/duck_stream.toml --out /tmp/st --set simulation.end_time=2.5
    python benchmarks/cluster_pairs.py scenes/duck_stream.toml /tmp/st
"""
from __future__ import annotations

import math
import time

import numpy as np
from numba import njit, prange

from sphsolid.kernels import PAIR_FASTMATH, w

SIZE = 4  # particles per cluster
FAR = 1.0e6  # m: where the padding dummies sit (out of every kernel's reach)


class Clusters:
    """Particles in clusters of ``SIZE`` (struct-of-arrays, padded), and the CSR lists of
    cluster pairs for the clusters of moving particles."""

    def __init__(self, x, nb, mass, rest_density, volume, H):
        n = x.shape[0]
        lo = x.min(axis=0) - 1e-9 * H
        c = np.floor((x - lo) / H).astype(np.int64)
        dims = c.max(axis=0) + 1
        cell = (c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]
        wall = np.arange(n) < nb
        key = np.lexsort((x[:, 2], wall, cell))
        cs, ws = cell[key], wall[key]
        first = np.ones(n, bool)
        first[1:] = (cs[1:] != cs[:-1]) | (ws[1:] != ws[:-1])
        gstart = np.flatnonzero(first)
        gend = np.append(gstart[1:], n)
        per = (gend - gstart + SIZE - 1) // SIZE
        ncl = int(per.sum())
        slot = np.full(ncl * SIZE, -1, np.int64)
        self.cl_wall = np.repeat(ws[gstart], per)
        self.cl_cell = np.repeat(cs[gstart], per)
        k = 0
        for g0, g1 in zip(gstart, gend):
            for p in range(g0, g1, SIZE):
                part = key[p:min(p + SIZE, g1)]
                slot[k * SIZE:k * SIZE + len(part)] = part
                k += 1
        self.slot = slot
        valid = slot >= 0
        s = np.where(valid, slot, 0)
        self.valid = valid
        self.X, self.Y, self.Z = (np.where(valid, x[s, e], FAR) for e in range(3))
        self.mass = np.where(valid, mass[s], 0.0)
        self.volume = np.where(valid, volume[s], 0.0)
        self.rest_density = np.where(valid, rest_density[s], 0.0)
        self.is_wall = np.where(valid, s < nb, True)
        self.dims = dims
        self.cells = np.stack([self.cl_cell // (dims[1] * dims[2]),
                               (self.cl_cell // dims[2]) % dims[1], self.cl_cell % dims[2]], 1)
        order = np.argsort(self.cl_cell, kind="stable")
        self.by_cell = order.astype(np.int64)
        self.cell_start = np.searchsorted(self.cl_cell[order],
                                          np.arange(int(np.prod(dims)) + 1)).astype(np.int64)
        self.moving = np.flatnonzero(~self.cl_wall).astype(np.int64)
        self.lo, self.hi = _boxes(self.X, self.Y, self.Z, valid, ncl)

    def pairs(self, rc):
        """(start, index): for each moving cluster, the clusters within rc of its box."""
        return _cluster_pairs(self.lo, self.hi, self.moving, self.cell_start, self.by_cell,
                              self.cells, self.dims, rc)

    def scatter(self, values, n):
        """Per-slot values of the moving clusters back to particle order (NaN elsewhere)."""
        out = np.full(n, np.nan)
        keep = self.valid & np.repeat(~self.cl_wall, SIZE)
        out[self.slot[keep]] = values[keep]
        return out


@njit(cache=True)
def _boxes(X, Y, Z, valid, ncl):
    lo = np.full((ncl, 3), 1e300)
    hi = np.full((ncl, 3), -1e300)
    for c in range(ncl):
        for a in range(SIZE):
            s = SIZE * c + a
            if valid[s]:
                for e, v in enumerate((X[s], Y[s], Z[s])):
                    lo[c, e] = min(lo[c, e], v)
                    hi[c, e] = max(hi[c, e], v)
    return lo, hi


@njit(cache=True)
def _cluster_pairs(lo, hi, moving, cell_start, by_cell, cells, dims, rc):
    start = np.zeros(moving.shape[0] + 1, np.int64)
    index = np.empty(max(1, moving.shape[0]) * 27 * 16, np.int32)
    m = 0
    for t in range(moving.shape[0]):
        ci = moving[t]
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    x0, y0, z0 = cells[ci, 0] + dx, cells[ci, 1] + dy, cells[ci, 2] + dz
                    if min(x0, y0, z0) < 0 or x0 >= dims[0] or y0 >= dims[1] or z0 >= dims[2]:
                        continue
                    cid = (x0 * dims[1] + y0) * dims[2] + z0
                    for u in range(cell_start[cid], cell_start[cid + 1]):
                        cj = by_cell[u]
                        d2 = 0.0
                        for e in range(3):
                            gap = max(lo[cj, e] - hi[ci, e], lo[ci, e] - hi[cj, e], 0.0)
                            d2 += gap * gap
                        if d2 < rc * rc:
                            if m == index.shape[0]:
                                grown = np.empty(2 * m, np.int32)
                                grown[:m] = index
                                index = grown
                            index[m] = cj
                            m += 1
        start[t + 1] = m
    return start, index[:m].copy()


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def cluster_density(kid, H, X, Y, Z, mass, volume, rest_density, is_wall, moving, start,
                    index, blocks, density):
    """Eq. (5) + walls for every slot of the moving clusters: per slot, the sum over the
    four slots of every listed cluster, contiguous loads, out-of-range pairs weighing 0."""
    for blk in prange(blocks.shape[0] - 1):
        for t in range(blocks[blk], blocks[blk + 1]):
            ci = moving[t]
            for a in range(SIZE):
                si = SIZE * ci + a
                xi, yi, zi = X[si], Y[si], Z[si]
                s_dyn = 0.0
                s_wall = 0.0
                for u in range(start[t], start[t + 1]):
                    cj = index[u]
                    for b in range(SIZE):
                        sj = SIZE * cj + b
                        ex, ey, ez = xi - X[sj], yi - Y[sj], zi - Z[sj]
                        wij = w(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
                        wall = is_wall[sj]
                        s_wall += volume[sj] * wij if wall else 0.0
                        s_dyn += 0.0 if wall else wij
                density[si] = mass[si] * s_dyn + rest_density[si] * s_wall


def blocks_by_work(start, threads):
    """Cluster rows per thread with near-equal cluster-pair counts."""
    cuts = [int(np.searchsorted(start, start[-1] * k / threads)) for k in range(1, threads)]
    return np.array([0, *cuts, len(start) - 1], np.int64)


def run_clusters(cl, kid, H, rc, threads=1):
    """Density of the moving particles by cluster pairs, in particle order (NaN elsewhere)."""
    start, index = cl.pairs(rc)
    out = np.zeros(cl.X.shape[0])
    cluster_density(kid, H, cl.X, cl.Y, cl.Z, cl.mass, cl.volume, cl.rest_density,
                    cl.is_wall, cl.moving, start, index, blocks_by_work(start, threads), out)
    return out


def main(argv=None) -> int:
    import numba

    from _common import alternating_medians
    from restored_ab import held_probe_state
    from sphsolid.physics.density import NUMBER_DENSITY, _density_rows

    args, sim = held_probe_state(__doc__, argv, 31)
    nbr = next(p for p in sim.passes if p.name == "neighbors")
    nbr.run(sim)  # lists of the positions now held
    dens = next(p for p in sim.passes if p.name == "density")
    if dens.model != NUMBER_DENSITY:
        raise SystemExit("the probe implements the number density (Eq. (5)) only")
    s, H, kid = sim.state, sim.H, sim.kernels.value
    nb, n = s.n_boundary, s.x.shape[0]
    pairs = int(sim.start[-1])
    t0 = time.perf_counter()
    cl = Clusters(s.x, nb, s.mass, s.rest_density, s.volume, H)
    t_cluster = time.perf_counter() - t0
    start, index = cl.pairs(H)
    t0 = time.perf_counter()
    start, index = cl.pairs(H)
    t_pairs = time.perf_counter() - t0
    computed = SIZE * SIZE * len(index)
    print(f"{args.scene}: {len(cl.moving)} moving clusters ({n - nb} particles in "
          f"{SIZE * len(cl.moving)} slots), {len(index)} cluster pairs = {computed} computed "
          f"pairs against {pairs} in range ({pairs / computed:.1%}); clustering "
          f"{t_cluster * 1e3:.1f} ms (NumPy), cluster-pair lists {t_pairs * 1e3:.2f} ms")
    rho_s = np.empty(n)
    vol_s = s.volume.copy()
    out = np.zeros(cl.X.shape[0])
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        blocks = blocks_by_work(start, threads)
        rows = (sim.blocks if threads == 2 and len(sim.blocks) == 3
                else np.array([0, sim.blocks[-1]], sim.blocks.dtype))

        def shipped():
            _density_rows(dens.model, kid, H, nb, s.x, s.mass, s.rest_density, vol_s,
                          sim.start, sim.index, rows, rho_s)

        def clustered():
            cluster_density(kid, H, cl.X, cl.Y, cl.Z, cl.mass, cl.volume, cl.rest_density,
                            cl.is_wall, cl.moving, start, index, blocks, out)

        a, b = alternating_medians(shipped, clustered, args.repeats)
        got = cl.scatter(out, n)
        diff = np.abs(got[nb:] - rho_s[nb:]).max() / rho_s[nb:].max()
        print(f"  {threads} thread(s): density shipped {a * 1e3:.3f} ms, cluster pairs "
              f"{b * 1e3:.3f} ms, cluster / shipped speed {a / b:.3f}; densities differ by "
              f"{diff:.1e} (relative)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
