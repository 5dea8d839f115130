"""Cell-linked list with a counting sort and a 27-cell stencil (Numba, parallel).

The grid covers a fixed box (the container plus its wall layers) with cubic cells of edge
>= H, so every neighbour of a particle lies in its own cell or one of the 26 around it.
Each build:

1. cell index of every particle (parallel);
2. counting sort into ``cell_start`` and a sorted particle order (serial, stable, O(N));
3. neighbour counts per query particle (parallel), an exclusive prefix sum (serial);
4. neighbour indices written per query particle (parallel).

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
def _count_neighbors(x, first, H2, lo, inv_cell, dims, cell_start, order, counts):
    for q in prange(x.shape[0] - first):
        i = q + first
        cx, cy, cz = _cell_of(x[i], lo, inv_cell, dims)
        c = 0
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    xx = cx + dx
                    if xx < 0 or xx >= dims[0]:
                        continue
                    cid = (z * dims[1] + y) * dims[0] + xx
                    for k in range(cell_start[cid], cell_start[cid + 1]):
                        j = order[k]
                        ex = x[i, 0] - x[j, 0]
                        ey = x[i, 1] - x[j, 1]
                        ez = x[i, 2] - x[j, 2]
                        if ex * ex + ey * ey + ez * ez < H2:
                            c += 1
        counts[q] = c


@njit(cache=True, parallel=True)
def _fill_neighbors(x, first, H2, lo, inv_cell, dims, cell_start, order, start, index):
    for q in prange(x.shape[0] - first):
        i = q + first
        cx, cy, cz = _cell_of(x[i], lo, inv_cell, dims)
        k0 = start[q]
        c = k0
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    xx = cx + dx
                    if xx < 0 or xx >= dims[0]:
                        continue
                    cid = (z * dims[1] + y) * dims[0] + xx
                    for k in range(cell_start[cid], cell_start[cid + 1]):
                        j = order[k]
                        ex = x[i, 0] - x[j, 0]
                        ey = x[i, 1] - x[j, 1]
                        ez = x[i, 2] - x[j, 2]
                        if ex * ex + ey * ey + ez * ez < H2:
                            index[c] = j
                            c += 1
        # insertion sort of this particle's slice (short, nearly sorted): the order of the
        # neighbours is then plain index order, independent of the grid and the stencil
        for a in range(k0 + 1, c):
            v = index[a]
            b = a - 1
            while b >= k0 and index[b] > v:
                index[b + 1] = index[b]
                b -= 1
            index[b + 1] = v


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
        self._cell_start = np.zeros(self.ncells + 1, dtype=np.int64)
        self._counts = np.empty(0, dtype=np.int64)
        self.start = np.zeros(1, dtype=np.int64)
        self.index = np.empty(0, dtype=np.int32)

    @classmethod
    def around(cls, x: np.ndarray, H: float) -> "CellList":
        """A grid that covers the points ``x`` (with one cell of margin)."""
        lo = x.min(axis=0) - H
        hi = x.max(axis=0) + H
        return cls(lo, hi, H)

    def build(self, x: np.ndarray, first: int = 0):
        """Neighbour lists of particles ``first..n-1`` among all ``n`` particles of ``x``."""
        n = x.shape[0]
        if self._cell.shape[0] != n:
            self._cell = np.empty(n, dtype=np.int64)
            self._order = np.empty(n, dtype=np.int64)
        if self._counts.shape[0] != n - first:
            self._counts = np.empty(n - first, dtype=np.int64)
            self.start = np.zeros(n - first + 1, dtype=np.int64)
        H2 = self.H * self.H
        _assign_cells(x, self.lo, self.inv_cell, self.dims, self._cell)
        _counting_sort(self._cell, self.ncells, self._cell_start, self._order)
        _count_neighbors(x, first, H2, self.lo, self.inv_cell, self.dims,
                         self._cell_start, self._order, self._counts)
        np.cumsum(self._counts, out=self.start[1:])
        total = int(self.start[-1])
        if self.index.shape[0] < total:
            self.index = np.empty(int(total * 1.25) + 16, dtype=np.int32)
        _fill_neighbors(x, first, H2, self.lo, self.inv_cell, self.dims,
                        self._cell_start, self._order, self.start, self.index)
        return self.start, self.index[:total]
