"""Cell-linked list with a counting sort and a (2 reach + 1)^3-cell stencil (Numba, parallel).

The grid covers a fixed box (the container plus its wall layers) with cubic cells of edge
> R / reach (R: the search radius, H or H + skin), so every neighbour of a particle lies
within ``reach`` cells of its own in each axis. ``reach = 2`` (the default) scans a 5^3
stencil of half-width cells: (2.5 R)^3 of candidates instead of the 27 full cells' (3 R)^3,
which makes a search cheaper on the duck scenes (``docs/performance.md``). Each build:

1. cell index of every particle (parallel);
2. counting sort into ``cell_start`` and a sorted particle order (serial, stable, O(N));
3. one parallel pass over the stencil, queries in cell order, writes each query's
   neighbours, in stencil order, into a fixed-width row (widened and redone in the rare
   step that overflows it); queries in cell order share their stencil cells in cache
   (faster than in index order, the same lists);
4. the rows are compacted into CSR (a serial prefix sum, a parallel copy).

With a skin ``delta > 0`` (Verlet 1967's neighbour list, as in molecular dynamics) steps
1-4 gather every pair closer than ``H + delta`` and remember the positions; later builds only
filter that superset down to the pairs closer than ``H`` (a linear, cache-friendly pass).
A pair of particles that have each moved at most ``delta / 2`` since, and are closer than H
now, was closer than ``H + delta`` then: it is in the superset. The few *fast* particles
that have moved further (a splash) are patched instead of searching every cell again:
each gets a fresh row (its slow neighbours from the superset's cell sort, where each slow
particle still lies within ``delta / 2`` of where it was sorted, and the fast ones from a
chain of the fast particles per cell, O(fast) per patch); the slow rows, filtered as usual,
keep the fast neighbours the superset holds and get the others appended (the transpose of
the fresh rows, less the superset's pairs, found by the search's own test on the positions
it was made from). Only when more than ``patch_fraction`` of the moving particles are fast
(default 1/32), at a change of n, or after :meth:`CellList.invalidate`, is the superset
rebuilt. Either way the lists hold exactly the pairs a fresh build gives.

Order: a query's neighbours come in the order of the last superset search's stencil scan
(the filter keeps it), a patched slow row's fast neighbours after them in index order, a
fast row's in its own scan order. That order is a function of the positions since that
search only, so the lists are identical for any thread count (every query writes only its
own slice; the transpose is serial) and for a run resumed from a checkpoint, because the
simulation invalidates the superset at the start of every frame and a resumed run starts at
a frame. They are not sorted by index:
sorting them costs about as much as the scan itself (an insertion sort of rows made of 27
to 125 sorted runs). The sums over neighbours therefore
depend on ``delta`` (and on when the superset was made) at round-off level only.

Points outside the grid are put in the nearest edge cell: they are still found exactly by
each other only if they stay within one cell layer, which the simulation's health check and
wall clamp guarantee.
"""
from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange


def row_blocks(start: np.ndarray, nblocks: int | None = None) -> np.ndarray:
    """Bounds of ``nblocks`` runs of consecutive rows of the CSR ``start`` that hold near
    equal numbers of entries: block b is rows ``blocks[b]:blocks[b + 1]`` (some may be
    empty). Default: one block per Numba thread.

    The pair loops run ``prange`` over these blocks instead of over the rows. Numba's
    ``prange`` hands each thread an equal share of the *rows*, and rows in cell order are
    not equal: on duck_stream restored at t = 2.5 s the first half of the rows (the pool,
    the duck) holds 112,477 pairs and the second (the jet, the splashes) 85,187, so the
    second thread would idle for a quarter of each pair pass. Each row's sum is made either
    way by one thread in its own order, so the results are the same bit for bit for any block
    count (``tests/unit/test_neighbors.py``)."""
    if nblocks is None:
        nblocks = numba.get_num_threads()
    out = np.empty(max(int(nblocks), 1) + 1, dtype=np.int64)
    _row_blocks(start, out)
    return out


@njit(cache=True)
def _row_blocks(start, out):
    """``out[b]`` = the row boundary nearest to b / B of the entries (B = the block count
    ``out.shape[0] - 1``), non-decreasing; ``out[0] = 0``, ``out[B]`` = the row count."""
    m = start.shape[0] - 1
    nblocks = out.shape[0] - 1
    first = start[0]
    total = start[m] - first
    out[0] = 0
    out[nblocks] = m
    for b in range(1, nblocks):
        target = first + (b * total) // nblocks
        lo = out[b - 1]  # targets rise: search from the last bound
        hi = m
        while lo < hi:  # the first row r in [lo, m] with start[r] >= target
            mid = (lo + hi) // 2
            if start[mid] < target:
                lo = mid + 1
            else:
                hi = mid
        if lo > out[b - 1] and target - start[lo - 1] < start[lo] - target:
            lo -= 1  # the boundary before is nearer
        out[b] = lo


@njit(cache=True)
def _cell_of(p, lo, inv_cell, dims):
    cx = int(math.floor((p[0] - lo[0]) * inv_cell))
    cy = int(math.floor((p[1] - lo[1]) * inv_cell))
    cz = int(math.floor((p[2] - lo[2]) * inv_cell))
    cx = min(max(cx, 0), dims[0] - 1)
    cy = min(max(cy, 0), dims[1] - 1)
    cz = min(max(cz, 0), dims[2] - 1)
    return cx, cy, cz


@njit(cache=True, parallel=True)
def _assign_cells(x, lo, inv_cell, dims, cell):
    for i in prange(x.shape[0]):
        cx, cy, cz = _cell_of(x[i], lo, inv_cell, dims)
        cell[i] = (cz * dims[1] + cy) * dims[0] + cx


@njit(cache=True)
def _counting_sort(cell, ncells, cell_start, order):
    cell_start[:] = 0
    for i in range(cell.shape[0]):
        cell_start[cell[i] + 1] += 1
    for c in range(ncells):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    for i in range(cell.shape[0]):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1


@njit(cache=True, parallel=True)
def _gather_sorted(x, order, xs):
    """Positions in cell order, so the stencil scan reads memory front to back."""
    for k in prange(order.shape[0]):
        j = order[k]
        xs[k, 0] = x[j, 0]
        xs[k, 1] = x[j, 1]
        xs[k, 2] = x[j, 2]


@njit(cache=True)
def _moving_in_cell_order(order, first, qorder):
    """Sorted positions k of the query particles (index >= first), in cell order."""
    m = 0
    for k in range(order.shape[0]):
        if order[k] >= first:
            qorder[m] = k
            m += 1


@njit(cache=True, parallel=True)
def _fill_capped(xs, first, R2, dims, reach, cell, cell_start, order, qorder, cap, rows,
                 counts):
    """One pass over the stencil of (2 reach + 1)^3 cells: the neighbours of query q go to
    rows[q*cap : q*cap+cap] in stencil order, as sorted positions k (``order[k]`` is the
    particle); ``counts[q]`` is the true count even when it exceeds ``cap``.

    Queries run in cell order (``qorder``), so that neighbouring queries, and one thread's
    consecutive queries, read the same stencil cells; the query's cell is the one it was
    sorted into (``cell``)."""
    nx = dims[0]
    ny = dims[1]
    for t in prange(qorder.shape[0]):
        kq = qorder[t]
        i = order[kq]
        q = i - first
        ci = cell[i]
        cx = ci % nx
        cy = (ci // nx) % ny
        cz = ci // (nx * ny)
        k0 = q * cap
        c = 0
        xi = xs[kq, 0]
        yi = xs[kq, 1]
        zi = xs[kq, 2]
        x0 = max(cx - reach, 0)
        x1 = min(cx + reach, nx - 1)
        for z in range(max(cz - reach, 0), min(cz + reach, dims[2] - 1) + 1):
            for y in range(max(cy - reach, 0), min(cy + reach, ny - 1) + 1):
                # the cells of a stencil row are consecutive in the sorted order
                row = (z * ny + y) * nx
                for k in range(cell_start[row + x0], cell_start[row + x1 + 1]):
                    ex = xi - xs[k, 0]
                    ey = yi - xs[k, 1]
                    ez = zi - xs[k, 2]
                    # branch-free: every candidate is written, kept only if close (a
                    # data-dependent branch here is mispredicted on a sixth of the candidates)
                    if c < cap:
                        rows[k0 + c] = k
                    c += ex * ex + ey * ey + ez * ez < R2
        counts[q] = c


@njit(cache=True, parallel=True)
def _filter(x, first, H2, sstart, sindex, blocks, counts, rows):
    """Pairs of the superset closer than H: query q's go to rows[sstart[q]:], in order.
    ``blocks``: :func:`row_blocks` of ``sstart``."""
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            i = q + first
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            c = sstart[q]
            for k in range(sstart[q], sstart[q + 1]):
                j = np.uint32(sindex[k])  # unsigned: see kernels.py
                ex = xi - x[j, 0]
                ey = yi - x[j, 1]
                ez = zi - x[j, 2]
                rows[c] = j  # branch-free: written always, kept only if the pair is close
                c += ex * ex + ey * ey + ez * ez < H2
            counts[q] = c - sstart[q]


@njit(cache=True)
def _filtered_lists(x, first, H2, sstart, sindex, sblocks, counts, rows, start, blocks, index):
    """The lists of a build without fast particles, in one call from Python: the superset
    filtered (``_filter``), the CSR offsets, its :func:`row_blocks` (``blocks``, sized by
    the caller) and the compaction. ``index`` must hold the superset's size. Returns the
    pair count. With ``_patched_lists``, one call per build saves the overhead of the
    separate calls from Python (``docs/performance.md``)."""
    _filter(x, first, H2, sstart, sindex, sblocks, counts, rows)
    m = counts.shape[0]
    start[0] = 0
    for q in range(m):
        start[q + 1] = start[q] + counts[q]
    _row_blocks(start, blocks)
    _compact_from(rows, sstart, start, blocks, index)
    return start[m]


@njit(cache=True, parallel=True)
def _compact_from(rows, sstart, start, blocks, index):
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            a = start[q]
            c = sstart[q]
            for k in range(start[q + 1] - a):
                index[a + k] = rows[c + k]


@njit(cache=True)
def _fast_particles(x, x0, half2, fast, flist):
    """Particles (queries or not) that moved more than ``sqrt(half2)`` since ``x0``:
    ``fast[i] = 1`` and listed in ``flist`` in index order. Returns their count, or -1 at a
    non-finite position (the caller then searches afresh and the health check reports it).
    Serial: a parallel version (flags and counts per block, then the list) is slower for
    the scenes' particle counts."""
    nf = 0
    for i in range(x.shape[0]):
        ex = x[i, 0] - x0[i, 0]
        ey = x[i, 1] - x0[i, 1]
        ez = x[i, 2] - x0[i, 2]
        d = ex * ex + ey * ey + ez * ez
        if d != d:
            return -1
        if d > half2:
            fast[i] = 1
            flist[nf] = i
            nf += 1
        else:
            fast[i] = 0
    return nf


@njit(cache=True)
def _bin_fast(x, flist, nf, lo, inv_cell, dims, head, nxt, fcell):
    """Chains the fast particles by the cell they are in now: ``head[c]`` is the first of
    cell c's (-1: none), ``nxt[t]`` the one after ``flist[t]``, each chain in index order
    (inserted from the last). ``head`` must be all -1 on entry; :func:`_unbin_fast` resets
    the cells used (``fcell``), so a patch costs O(nf), not O(cells)."""
    for t in range(nf - 1, -1, -1):
        cx, cy, cz = _cell_of(x[flist[t]], lo, inv_cell, dims)
        c = (cz * dims[1] + cy) * dims[0] + cx
        fcell[t] = c
        nxt[t] = head[c]
        head[c] = t


@njit(cache=True)
def _unbin_fast(nf, head, fcell):
    for t in range(nf):
        head[fcell[t]] = -1


@njit(cache=True, parallel=True)
def _fresh_rows(x, flist, nf, H2, lo, inv_cell, dims, reach, cell_start, order, fast, head,
                nxt, cap, rows, counts):
    """The neighbours now of each fast particle ``flist[t]``: the slow ones from the
    superset's cell sort (a slow particle is within skin / 2 of where it was sorted, so
    one closer than H now was closer than H + skin / 2 < R then: in the stencil), then the
    fast ones from their own chains (``_bin_fast``, cells at the current positions), both
    in stencil order. Row t goes to rows[t*cap:], in that order.

    The chains keep a patch O(nf) where testing every pair of fast particles would be
    O(nf^2), and the slow scan is branch-free; both matter for a splash of thousands of fast
    particles (``docs/performance.md``)."""
    for t in prange(nf):
        f = flist[t]
        cx, cy, cz = _cell_of(x[f], lo, inv_cell, dims)
        xf = x[f, 0]
        yf = x[f, 1]
        zf = x[f, 2]
        k0 = t * cap
        c = 0
        x0 = max(cx - reach, 0)
        x1 = min(cx + reach, dims[0] - 1)
        for z in range(max(cz - reach, 0), min(cz + reach, dims[2] - 1) + 1):
            for y in range(max(cy - reach, 0), min(cy + reach, dims[1] - 1) + 1):
                row = (z * dims[1] + y) * dims[0]
                for k in range(cell_start[row + x0], cell_start[row + x1 + 1]):
                    j = order[k]
                    ex = xf - x[j, 0]
                    ey = yf - x[j, 1]
                    ez = zf - x[j, 2]
                    # branch-free, as in _fill_capped: written always, kept only if close
                    if c < cap:
                        rows[k0 + c] = j
                    c += (ex * ex + ey * ey + ez * ez < H2) & (fast[j] == 0)
        for z in range(max(cz - reach, 0), min(cz + reach, dims[2] - 1) + 1):
            for y in range(max(cy - reach, 0), min(cy + reach, dims[1] - 1) + 1):
                row = (z * dims[1] + y) * dims[0]
                for cell in range(row + x0, row + x1 + 1):
                    u = head[cell]
                    while u >= 0:
                        g = flist[u]
                        ex = xf - x[g, 0]
                        ey = yf - x[g, 1]
                        ez = zf - x[g, 2]
                        if ex * ex + ey * ey + ez * ez < H2:
                            if c < cap:
                                rows[k0 + c] = g
                            c += 1
                        u = nxt[u]
        counts[t] = c


@njit(cache=True)
def _in_superset(xb, i, j, R2):
    """Whether query i's superset row holds j: the search's own test, on the positions it
    was made from, in its operand order (so the same rounding)."""
    ex = xb[i, 0] - xb[j, 0]
    ey = xb[i, 1] - xb[j, 1]
    ez = xb[i, 2] - xb[j, 2]
    return ex * ex + ey * ey + ez * ez < R2


@njit(cache=True)
def _fast_extras(first, flist, nf, fast, rows, cap, fcounts, xb, R2, estart, extra):
    """The fast neighbours that slow query q's filtered row lacks: ``extra[estart[q]:
    estart[q + 1]]``, in index order. A fast particle closer than H now is in the filtered
    row if the superset held the pair, so only the others are added: the transpose of the
    fresh rows (a pair's distance is the same either way), less the superset's pairs.
    Serial, so the order is fixed."""
    estart[:] = 0
    for t in range(nf):
        f = flist[t]
        for c in range(fcounts[t]):
            j = rows[t * cap + c]
            if j >= first and fast[j] == 0 and not _in_superset(xb, j, f, R2):
                estart[j - first + 1] += 1
    for q in range(estart.shape[0] - 1):
        estart[q + 1] += estart[q]
    fill = estart[:-1].copy()
    for t in range(nf):
        f = flist[t]
        for c in range(fcounts[t]):
            j = rows[t * cap + c]
            if j >= first and fast[j] == 0 and not _in_superset(xb, j, f, R2):
                extra[fill[j - first]] = f
                fill[j - first] += 1


@njit(cache=True)
def _patched_lists(first, flist, nf, fast, prows, cap, fcounts, xb, R2, counts, frows, sstart,
                   estart, extra, fpos, start, blocks, index):
    """The lists after a patch, in one call from Python: the extras of the slow rows
    (``_fast_extras``), the row lengths (a fast query's fresh row; a slow row's filtered
    row plus its extras), the CSR offsets, :func:`row_blocks` and the compaction.
    ``index`` must hold ``counts.sum() + 2 fcounts.sum()``. Returns the pair count."""
    _fast_extras(first, flist, nf, fast, prows, cap, fcounts, xb, R2, estart, extra)
    m = counts.shape[0]
    fpos[:] = -1  # the fresh row of each fast query, by row
    for t in range(nf):
        if flist[t] >= first:  # a fast non-query particle has no row of its own
            fpos[flist[t] - first] = t
    start[0] = 0
    for q in range(m):
        t = fpos[q]
        if t >= 0:
            start[q + 1] = start[q] + fcounts[t]
        else:
            start[q + 1] = start[q] + counts[q] + estart[q + 1] - estart[q]
    _row_blocks(start, blocks)
    _compact_patched(frows, sstart, counts, estart, extra, fpos, prows, cap, start, blocks,
                     index)
    return start[m]


@njit(cache=True, parallel=True)
def _compact_patched(frows, sstart, counts, estart, extra, fpos, rows, cap, start, blocks,
                     index):
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            a = start[q]
            t = fpos[q]
            if t >= 0:
                for k in range(start[q + 1] - a):
                    index[a + k] = rows[t * cap + k]
            else:
                c = sstart[q]
                nq = counts[q]
                for k in range(nq):
                    index[a + k] = frows[c + k]
                e = estart[q]
                for k in range(estart[q + 1] - e):
                    index[a + nq + k] = extra[e + k]


@njit(cache=True, parallel=True)
def _compact(rows, cap, order, start, index):
    """CSR of the capped rows, sorted positions translated to particle indices."""
    for q in prange(start.shape[0] - 1):
        a = start[q]
        for k in range(start[q + 1] - a):
            index[a + k] = order[rows[q * cap + k]]


class CellList:
    """A reusable cell grid over the box ``[lo, hi]`` for support radius ``H`` [m], with an
    optional Verlet ``skin`` [m] (0: every build searches the cells); ``patch_fraction``:
    the share of moving particles past skin / 2 up to which builds patch the superset's
    lists instead of searching again (0: search as soon as one is)."""

    def __init__(self, lo, hi, H: float, skin: float = 0.0, reach: int = 2,
                 patch_fraction: float = 1.0 / 32.0):
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if not np.all(hi > lo):
            raise ValueError("cell grid needs hi > lo in every axis")
        self.H = float(H)
        self.skin = float(skin)
        if not self.skin >= 0.0:
            raise ValueError("cell list skin must be >= 0")
        # the superset radius, a hair over H + skin so that rounding never loses a pair the
        # displacement bound guarantees
        self.R = (self.H + self.skin) * (1.0 + 1e-9) if self.skin > 0.0 else self.H
        self.lo = lo.copy()
        extent = hi - lo
        # cells strictly wider than R / reach (by 1e-9 relative), so that a pair closer than
        # R is at most ``reach`` cells apart in each axis; with cells exactly R / reach wide,
        # rounding in floor((x - lo) / cell) could put such a pair reach + 1 cells apart
        self.reach = int(reach)
        if self.reach < 1:
            raise ValueError("cell list reach must be >= 1")
        dims = np.maximum(np.floor(extent * self.reach / (self.R * (1.0 + 1e-9))).astype(np.int64), 1)
        self.cell_size = float(np.min(extent / dims))
        self.dims = dims
        self.ncells = int(np.prod(dims))
        self.inv_cell = 1.0 / self.cell_size
        self._cell = np.empty(0, dtype=np.int64)
        self._order = np.empty(0, dtype=np.int64)
        self._xs = np.empty((0, 3), dtype=np.float64)
        self._qorder = np.empty(0, dtype=np.int64)
        self._cell_start = np.zeros(self.ncells + 1, dtype=np.int64)
        self._counts = np.empty(0, dtype=np.int64)
        self.start = np.zeros(1, dtype=np.int64)
        self.index = np.empty(0, dtype=np.int32)
        # the last lists' rows in one block per Numba thread, of near-equal pair counts
        # (row_blocks), for the pair loops
        self.blocks = row_blocks(self.start)
        self._rows = np.empty(0, dtype=np.int32)
        # row capacity per query: a lattice has 4/3 pi (H/cell)^3-ish neighbours; start at
        # twice a lattice's count at spacing H/2 and widen on demand
        self.cap = 64
        # skin bookkeeping: positions, count and first query of the last superset search
        self._x_build = np.empty((0, 3), dtype=np.float64)
        self._R2_build = 0.0
        self._first_build = -1
        self._sstart = np.zeros(1, dtype=np.int64)
        self._sindex = np.empty(0, dtype=np.int32)
        self._frows = np.empty(0, dtype=np.int32)
        self._sblocks = None  # row_blocks of the superset
        # the particles that moved more than skin / 2 since the superset (``_patch``)
        self._fast = np.zeros(0, dtype=np.int8)
        self._flist = np.empty(0, dtype=np.int64)
        self._prows = np.empty(0, dtype=np.int32)
        # the fast particles chained by cell (_bin_fast): heads per cell, links, their cells
        self._fhead = np.empty(0, dtype=np.int64)
        self._fnext = np.empty(0, dtype=np.int64)
        self._fcell = np.empty(0, dtype=np.int64)
        # the patch's buffers: extras of the slow rows, their offsets, fast rows by row
        self._extra = np.empty(0, dtype=np.int32)
        self._estart = np.empty(0, dtype=np.int64)
        self._fpos = np.empty(0, dtype=np.int64)
        self.patch_fraction = float(patch_fraction)
        self.searches = 0  # superset (cell) searches made, for the benchmarks
        self.patches = 0   # builds that patched the superset's lists for fast particles

    @classmethod
    def around(cls, x: np.ndarray, H: float) -> "CellList":
        """A grid that covers the points ``x`` (with one cell of margin)."""
        lo = x.min(axis=0) - H
        hi = x.max(axis=0) + H
        return cls(lo, hi, H)

    def cell_keys(self, x: np.ndarray) -> np.ndarray:
        """The linear cell index of every point of ``x`` (z, then y, then x)."""
        keys = np.empty(x.shape[0], dtype=np.int64)
        _assign_cells(x, self.lo, self.inv_cell, self.dims, keys)
        return keys

    def invalidate(self) -> None:
        """Make the next :meth:`build` search the cells (a frame start: see the module doc)."""
        self._first_build = -1

    def build(self, x: np.ndarray, first: int = 0):
        """Neighbour lists of particles ``first..n-1`` among all ``n`` particles of ``x``."""
        if self.skin <= 0.0:
            return self._search(x, first, self.H)
        n = x.shape[0]
        m = n - first
        half = 0.5 * self.skin
        nf = 0
        fresh = self._first_build != first or self._x_build.shape[0] != n
        if not fresh:
            if self._fast.shape[0] != n:
                self._fast = np.zeros(n, dtype=np.int8)
                self._flist = np.empty(n, dtype=np.int64)
            nf = _fast_particles(x, self._x_build, half * half, self._fast, self._flist)
            fresh = nf < 0 or nf > self.patch_fraction * m
        if fresh:
            nf = 0
            sstart, sindex = self._search(x, first, self.R)
            self._sstart = sstart.copy()
            if self._sindex.shape[0] < sindex.shape[0]:
                self._sindex = np.empty(int(sindex.shape[0] * 1.25) + 16, dtype=np.int32)
            self._sindex[:sindex.shape[0]] = sindex
            self._x_build = x.copy()
            self._sblocks = None
            self._R2_build = self.R * self.R  # as _search squares it
            self._first_build = first
        total_s = int(self._sstart[-1])
        if self._frows.shape[0] < total_s:
            self._frows = np.empty(int(total_s * 1.25) + 16, dtype=np.int32)
        if self._counts.shape[0] != m:
            self._counts = np.empty(m, dtype=np.int64)
            self.start = np.zeros(m + 1, dtype=np.int64)
        H2 = self.H * self.H
        if nf == 0:
            sblocks = self._superset_blocks()
            if self.index.shape[0] < total_s:  # the filtered lists fit in the superset's
                self.index = np.empty(int(total_s * 1.25) + 16, dtype=np.int32)
            if self.blocks.shape[0] != sblocks.shape[0]:
                self.blocks = np.empty(sblocks.shape[0], dtype=np.int64)
            total = _filtered_lists(x, first, H2, self._sstart, self._sindex, sblocks,
                                    self._counts, self._frows, self.start, self.blocks,
                                    self.index)
            return self.start, self.index[:total]
        return self._patch(x, first, nf)

    def _superset_blocks(self) -> np.ndarray:
        """:func:`row_blocks` of the superset, kept until the next search or a change of
        the thread count."""
        threads = numba.get_num_threads()
        if self._sblocks is None or self._sblocks.shape[0] != threads + 1:
            self._sblocks = row_blocks(self._sstart, threads)
        return self._sblocks

    def _patch(self, x: np.ndarray, first: int, nf: int):
        """Lists from the superset for the slow particles and fresh rows for the ``nf`` fast
        ones (moved more than skin / 2 since the superset; see the module doc)."""
        self.patches += 1
        m = x.shape[0] - first
        H2 = self.H * self.H
        fast, flist = self._fast, self._flist
        # every row filtered as usual: a slow row keeps its fast neighbours that the
        # superset holds; the fast rows are replaced below
        _filter(x, first, H2, self._sstart, self._sindex, self._superset_blocks(),
                self._counts, self._frows)
        fcounts = np.empty(nf, dtype=np.int64)
        if self._fhead.shape[0] != self.ncells:
            self._fhead = np.full(self.ncells, -1, dtype=np.int64)
        if self._fnext.shape[0] < nf:
            self._fnext = np.empty(x.shape[0], dtype=np.int64)
            self._fcell = np.empty(x.shape[0], dtype=np.int64)
        _bin_fast(x, flist, nf, self.lo, self.inv_cell, self.dims, self._fhead, self._fnext,
                  self._fcell)
        try:
            while True:
                if self._prows.shape[0] < nf * self.cap:
                    self._prows = np.empty(nf * self.cap, dtype=np.int32)
                _fresh_rows(x, flist, nf, H2, self.lo, self.inv_cell, self.dims, self.reach,
                            self._cell_start, self._order, fast, self._fhead, self._fnext,
                            self.cap, self._prows, fcounts)
                most = int(fcounts.max())
                if most <= self.cap:
                    break
                self.cap = int(most * 1.25) + 1
        finally:  # the chains must be empty for the next patch, even after an interrupt
            _unbin_fast(nf, self._fhead, self._fcell)
        nfresh = int(fcounts.sum())
        if self._extra.shape[0] < nfresh:
            self._extra = np.empty(int(nfresh * 1.25) + 16, dtype=np.int32)
        if self._estart.shape[0] != m + 1:
            self._estart = np.empty(m + 1, dtype=np.int64)
            self._fpos = np.empty(m, dtype=np.int64)
        # every slow row keeps at most its filtered superset row plus its extras (at most
        # one per fresh-row entry), every fast row its fresh row
        bound = int(self._sstart[-1]) + 2 * nfresh
        if self.index.shape[0] < bound:
            self.index = np.empty(int(bound * 1.25) + 16, dtype=np.int32)
        threads = numba.get_num_threads()
        if self.blocks.shape[0] != threads + 1:
            self.blocks = np.empty(threads + 1, dtype=np.int64)
        total = _patched_lists(first, flist, nf, fast, self._prows, self.cap, fcounts,
                               self._x_build, self._R2_build, self._counts, self._frows,
                               self._sstart, self._estart, self._extra, self._fpos, self.start,
                               self.blocks, self.index)
        return self.start, self.index[:total]

    def _search(self, x: np.ndarray, first: int, radius: float):
        """Cell search: pairs closer than ``radius`` (<= the cell edge)."""
        self.searches += 1
        n = x.shape[0]
        m = n - first
        if self._cell.shape[0] != n:
            self._cell = np.empty(n, dtype=np.int64)
            self._order = np.empty(n, dtype=np.int64)
            self._xs = np.empty((n, 3), dtype=np.float64)
        if self._counts.shape[0] != m:
            self._counts = np.empty(m, dtype=np.int64)
            self.start = np.zeros(m + 1, dtype=np.int64)
        if self._qorder.shape[0] != m:
            self._qorder = np.empty(m, dtype=np.int64)
        R2 = radius * radius
        _assign_cells(x, self.lo, self.inv_cell, self.dims, self._cell)
        _counting_sort(self._cell, self.ncells, self._cell_start, self._order)
        _gather_sorted(x, self._order, self._xs)
        _moving_in_cell_order(self._order, first, self._qorder)
        while True:
            if self._rows.shape[0] < m * self.cap:
                self._rows = np.empty(m * self.cap, dtype=np.int32)
            _fill_capped(self._xs, first, R2, self.dims, self.reach, self._cell,
                         self._cell_start, self._order, self._qorder, self.cap, self._rows,
                         self._counts)
            most = int(self._counts.max()) if m else 0
            if most <= self.cap:
                break
            self.cap = int(most * 1.25) + 1  # a crowded step: widen the rows and redo
        np.cumsum(self._counts, out=self.start[1:])
        total = int(self.start[-1])
        if self.index.shape[0] < total:
            self.index = np.empty(int(total * 1.25) + 16, dtype=np.int32)
        _compact(self._rows, self.cap, self._order, self.start, self.index)
        self.blocks = row_blocks(self.start)
        return self.start, self.index[:total]
