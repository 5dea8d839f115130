"""Neighbour lists of a domain that wraps around on some axes (periodic boundaries).

A particle within H of a periodic face has neighbours on the far side of the domain.
:class:`PeriodicCellList` finds them with images: before each search it copies every
particle (walls included) that lies within H of a periodic face to the other side,
shifted by one period ``L`` (two or three periods' worth of shifts at an edge or a corner
of several periodic axes), searches the cells over the originals and their images, and
maps each image found back to the particle it copies. The lists therefore hold the real
particle's index ``j``; the pair loops take the nearest image of ``x_i - x_j``
(``kernels.minimum_image``), which for a pair closer than H is the image the search found,
because a periodic axis is longer than 2 H (the scene loader refuses shorter ones).

The images are a function of the positions alone and are made in a fixed order (shift by
shift, particles in index order), so the lists are the same for any thread count, as the
cell list's are. The search has no Verlet skin: the images change from step to step as
particles cross the band near a face, and the cell list's superset is kept per index.
"""
from __future__ import annotations

import itertools

import numpy as np
from numba import njit, prange

from .cell_list import CellList


@njit(cache=True, parallel=True)
def _remap(index, nb, nimg, orig, out):
    """``out[k]``: the particle that entry ``index[k]`` of the search over
    ``[walls, images, moving]`` is: a wall as it is, an image the particle it copies, a
    moving particle its index less the images'."""
    for k in prange(index.shape[0]):
        j = np.int64(index[k])
        if j < nb:
            out[k] = j
        elif j < nb + nimg:
            out[k] = orig[j - nb]
        else:
            out[k] = j - nimg


class PeriodicCellList(CellList):
    """A :class:`CellList` over ``[lo, hi]`` (the domain ``[box_lo, box_hi]`` with margins)
    whose domain wraps on ``axes`` (0, 1, 2 for x, y, z)."""

    def __init__(self, lo, hi, H: float, box_lo, box_hi, axes, reach: int = 2):
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        self.box_lo = np.asarray(box_lo, dtype=np.float64).copy()
        self.box_hi = np.asarray(box_hi, dtype=np.float64).copy()
        self.axes = tuple(sorted(int(a) for a in axes))
        for a in self.axes:  # the images lie up to H outside the domain
            lo[a] = min(lo[a], self.box_lo[a] - 1.01 * H)
            hi[a] = max(hi[a], self.box_hi[a] + 1.01 * H)
        super().__init__(lo, hi, H, skin=0.0, reach=reach, patch_fraction=0.0)
        period = self.box_hi - self.box_lo
        self.shifts = []  # each nonzero combination of -1, 0, +1 periods on the axes
        for combo in itertools.product((-1, 0, 1), repeat=len(self.axes)):
            if any(combo):
                s = np.zeros(3)
                for a, k in zip(self.axes, combo):
                    s[a] = k * period[a]
                self.shifts.append((dict(zip(self.axes, combo)), s))
        self._mapped = np.empty(0, dtype=np.int32)
        self.images = 0  # images made by the last build, for tests and benchmarks

    def images_of(self, x: np.ndarray):
        """(positions, originals) of the images of the points ``x``: for each shift, the
        points within H of every face it crosses, moved across."""
        H = self.H
        pos, orig = [], []
        for combo, s in self.shifts:
            near = np.ones(x.shape[0], dtype=bool)
            for a, k in combo.items():
                if k > 0:    # image beyond the upper face of a point near the lower one
                    near &= x[:, a] < self.box_lo[a] + H
                elif k < 0:  # and the other way round
                    near &= x[:, a] >= self.box_hi[a] - H
            idx = np.flatnonzero(near)
            if len(idx):
                pos.append(x[idx] + s)
                orig.append(idx)
        if not pos:
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        return np.concatenate(pos), np.concatenate(orig).astype(np.int64)

    def build(self, x: np.ndarray, first: int = 0):
        """Neighbour lists of particles ``first..n-1`` among all ``n`` of ``x`` and their
        images across the periodic faces, as indices of ``x``."""
        img, orig = self.images_of(x)
        nimg = img.shape[0]
        self.images = nimg
        xe = np.concatenate([x[:first], img, x[first:]]) if nimg else x
        start, index = super().build(xe, first + nimg)
        if self._mapped.shape[0] < index.shape[0]:
            self._mapped = np.empty(int(index.shape[0] * 1.25) + 16, dtype=np.int32)
        out = self._mapped[:index.shape[0]]
        _remap(index, first, nimg, orig, out)
        return start, out
