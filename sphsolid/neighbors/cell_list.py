"""Cell-linked list with a counting sort and a 27-cell stencil (Numba, parallel).

The grid covers a fixed box (the container plus its wall layers) with cubic cells of edge
>= H, so every neighbour of a particle lies in its own cell or one of the 26 around it.
Each build:

1. cell index of every particle (parallel);
2. counting sort into ``cell_start`` and a sorted particle order (serial, stable, O(N));
3. one parallel pass over the 27-cell stencil writes each query's neighbours, sorted by
   index, into a fixed-width row (widened and redone in the rare step that overflows it);
4. the rows are compacted into CSR (a serial prefix sum, a parallel copy).

Every query writes only its own slice, in a fixed stencil and sorted order, so the lists
are identical for any thread count. Points outside the grid are put in the nearest edge
cell: they are still found exactly by each other only if they stay within one cell layer,
which the simulation's health check and wall clamp guarantee.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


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


@njit(cache=True, parallel=True)
def _fill_capped(x, xs, first, H2, lo, inv_cell, dims, cell_start, order, cap, rows, counts):
    """One pass over the 27-cell stencil: neighbours of query q go to rows[q*cap : q*cap+cap],
    sorted by index; ``counts[q]`` is the true count even when it exceeds ``cap``."""
    for q in prange(x.shape[0] - first):
        i = q + first
        cx, cy, cz = _cell_of(x[i], lo, inv_cell, dims)
        k0 = q * cap
        c = 0
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                x0 = max(cx - 1, 0)
                x1 = min(cx + 1, dims[0] - 1)
                # the three cells of a stencil row are consecutive in the sorted order
                row = (z * dims[1] + y) * dims[0]
                for k in range(cell_start[row + x0], cell_start[row + x1 + 1]):
                    ex = xi - xs[k, 0]
                    ey = yi - xs[k, 1]
                    ez = zi - xs[k, 2]
                    if ex * ex + ey * ey + ez * ez < H2:
                        j = order[k]
                        if c < cap:
                            # insertion into the sorted row (short and nearly sorted): the
                            # order is then plain index order, independent of the grid
                            b = k0 + c - 1
                            while b >= k0 and rows[b] > j:
                                rows[b + 1] = rows[b]
                                b -= 1
                            rows[b + 1] = j
                        c += 1
        counts[q] = c


@njit(cache=True, parallel=True)
def _compact(rows, cap, start, index):
    for q in prange(start.shape[0] - 1):
        a = start[q]
        for k in range(start[q + 1] - a):
            index[a + k] = rows[q * cap + k]


class CellList:
    """A reusable cell grid over the box ``[lo, hi]`` for support radius ``H`` [m]."""

    def __init__(self, lo, hi, H: float):
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if not np.all(hi > lo):
            raise ValueError("cell grid needs hi > lo in every axis")
        self.H = float(H)
        self.lo = lo.copy()
        extent = hi - lo
        # cells strictly wider than H (by 1e-9 relative): with cells exactly H wide, rounding
        # in floor((x - lo) / cell) can put a pair just under H apart two cells apart
        dims = np.maximum(np.floor(extent / (self.H * (1.0 + 1e-9))).astype(np.int64), 1)
        self.cell_size = float(np.min(extent / dims))
        self.dims = dims
        self.ncells = int(np.prod(dims))
        self.inv_cell = 1.0 / self.cell_size
        self._cell = np.empty(0, dtype=np.int64)
        self._order = np.empty(0, dtype=np.int64)
        self._xs = np.empty((0, 3), dtype=np.float64)
        self._cell_start = np.zeros(self.ncells + 1, dtype=np.int64)
        self._counts = np.empty(0, dtype=np.int64)
        self.start = np.zeros(1, dtype=np.int64)
        self.index = np.empty(0, dtype=np.int32)
        self._rows = np.empty(0, dtype=np.int32)
        # row capacity per query: a lattice has 4/3 pi (H/cell)^3-ish neighbours; start at
        # twice a lattice's count at spacing H/2 and widen on demand
        self.cap = 64

    @classmethod
    def around(cls, x: np.ndarray, H: float) -> "CellList":
        """A grid that covers the points ``x`` (with one cell of margin)."""
        lo = x.min(axis=0) - H
        hi = x.max(axis=0) + H
        return cls(lo, hi, H)

    def build(self, x: np.ndarray, first: int = 0):
        """Neighbour lists of particles ``first..n-1`` among all ``n`` particles of ``x``."""
        n = x.shape[0]
        m = n - first
        if self._cell.shape[0] != n:
            self._cell = np.empty(n, dtype=np.int64)
            self._order = np.empty(n, dtype=np.int64)
            self._xs = np.empty((n, 3), dtype=np.float64)
        if self._counts.shape[0] != m:
            self._counts = np.empty(m, dtype=np.int64)
            self.start = np.zeros(m + 1, dtype=np.int64)
        H2 = self.H * self.H
        _assign_cells(x, self.lo, self.inv_cell, self.dims, self._cell)
        _counting_sort(self._cell, self.ncells, self._cell_start, self._order)
        _gather_sorted(x, self._order, self._xs)
        while True:
            if self._rows.shape[0] < m * self.cap:
                self._rows = np.empty(m * self.cap, dtype=np.int32)
            _fill_capped(x, self._xs, first, H2, self.lo, self.inv_cell, self.dims, self._cell_start,
                         self._order, self.cap, self._rows, self._counts)
            most = int(self._counts.max()) if m else 0
            if most <= self.cap:
                break
            self.cap = int(most * 1.25) + 1  # a crowded step: widen the rows and redo
        np.cumsum(self._counts, out=self.start[1:])
        total = int(self.start[-1])
        if self.index.shape[0] < total:
            self.index = np.empty(int(total * 1.25) + 16, dtype=np.int32)
        _compact(self._rows, self.cap, self.start, self.index)
        return self.start, self.index[:total]
