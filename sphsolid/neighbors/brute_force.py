"""O(N^2) neighbour search, kept in the package as the oracle the cell list is tested against."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..kernels import NO_PERIOD, minimum_image


@njit(cache=True)
def _count(x, first, H2, counts, box):
    n = x.shape[0]
    for i in range(first, n):
        c = 0
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            dx, dy, dz = minimum_image(dx, dy, dz, box)
            if dx * dx + dy * dy + dz * dz < H2:
                c += 1
        counts[i - first] = c


@njit(cache=True)
def _fill(x, first, H2, start, index, box):
    n = x.shape[0]
    for i in range(first, n):
        k = start[i - first]
        for j in range(n):
            dx = x[i, 0] - x[j, 0]
            dy = x[i, 1] - x[j, 1]
            dz = x[i, 2] - x[j, 2]
            dx, dy, dz = minimum_image(dx, dy, dz, box)
            if dx * dx + dy * dy + dz * dz < H2:
                index[k] = j
                k += 1


def brute_force_neighbors(x: np.ndarray, H: float, first: int = 0, box=NO_PERIOD):
    """All pairs within ``H`` by direct comparison; neighbours of each particle in index
    order. ``box``: the domain's periods (``kernels.period_box``): a pair's separation is
    then its nearest image's."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    counts = np.zeros(x.shape[0] - first, dtype=np.int64)
    _count(x, first, H * H, counts, box)
    start = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    index = np.empty(start[-1], dtype=np.int32)
    _fill(x, first, H * H, start, index, box)
    return start, index
