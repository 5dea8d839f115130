"""Walls as boundary particles: Akinci, Ihmsen, Akinci, Solenthaler & Teschner 2012,
"Versatile rigid-fluid coupling for incompressible SPH", ACM TOG 31(4):62.

* Walls are sampled as ``layers`` sheets of particles at spacing d outside each wall face,
  on the scene lattice continued through the wall (edges and corners included), so the
  first wall sheet sits d from the first fluid sheet.
* Boundary volume (Akinci Eq. 4): ``V_b = 1 / sum_k W_bk`` over wall particles k, b included.
* A wall particle contributes ``psi_b = rho0_i V_b`` to the density of a fluid particle i
  (Akinci Eq. 5; see ``density.py``) and mirrors its pressure (``pressure_wcsph.py``).

Deviation, calibration: Akinci's V_b over-weights a lattice wall. With the cubic kernel,
H = 2d and two sheets, a fluid particle one spacing above a flat wall sees 1.026 rho0
(docs/physics.md (Walls)); at c = 10 v_max that 2.6% is a wall pressure several times the
hydrostatic pressure of a tank, which lifts the fluid off the floor. We scale every V_b
by the factor that gives that particle exactly rho0 (computed once per kernel, H/d and
layer count by :func:`flat_wall_calibration`); ``tests/unit/test_density_boundary.py`` checks it.

Safety net (Müller et al. 2003 style collision handling, docs/physics.md (Walls)): after each
step a particle beyond a wall face is put back on the face and its normal velocity into
the wall is removed; such clamps are counted per frame. A particle beyond the outermost
wall sheet has tunnelled through the wall and stops the run.
*Departure from the usual clamp*, to the interior less d/2 with a reflected, damped
normal velocity: the face lies half a spacing outside the fluid's first lattice
layer (where the lattice starts), so a clamped particle sits 0.5 d from the first wall
sheet and the wall's mirrored pressure pushes it back within a step or two; an
inelastic stop (no reflection) adds no energy. ``tests/cli/test_run.py``
(``test_wall_safety_clamp_keeps_a_fast_particle_inside``) covers it. The run stops
(``escape``) a full layer count of spacings beyond the face, half a spacing past the
outermost sheet.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, minimum_image, period_box, w
from ..neighbors import CellList


def _axis_coords(lo, hi, d, layers, inside: bool, below: bool, above: bool):
    n = int(np.floor((hi - lo) / d + 1e-9))
    parts, tags = [], []
    if below:
        parts.append(lo - (np.arange(layers) + 0.5) * d)
        tags.append(np.full(layers, -1))
    if inside:
        parts.append(lo + (np.arange(n) + 0.5) * d)
        tags.append(np.zeros(n, dtype=int))
    if above:
        parts.append(hi + (np.arange(layers) + 0.5) * d)
        tags.append(np.full(layers, 1))
    return np.concatenate(parts), np.concatenate(tags)


def sample_walls(kind: str, lower, upper, d: float, layers: int, periodic=()) -> np.ndarray:
    """Wall particle positions [m]: all six faces of a closed ``box``, or only the bottom
    (-z) face of a ``floor``, which extends ``layers`` sheets past the domain's sides, except
    along the ``periodic`` axes (0, 1 for x, y), where it spans the domain's period exactly
    and continues through the periodic faces as its own image."""
    if kind == "none":
        return np.zeros((0, 3))
    lower = np.asarray(lower, float)
    upper = np.asarray(upper, float)
    coords = []
    for ax in range(3):
        if ax in periodic:
            coords.append(_axis_coords(lower[ax], upper[ax], d, layers, True, False, False))
        elif kind == "box" or ax < 2:
            coords.append(_axis_coords(lower[ax], upper[ax], d, layers, True, True, True))
        else:  # floor: only the sheets below the bottom face
            coords.append(_axis_coords(lower[ax], upper[ax], d, layers, False, True, False))
    (cx, tx), (cy, ty), (cz, tz) = coords
    gx, gy, gz = np.meshgrid(cx, cy, cz, indexing="ij")
    hx, hy, hz = np.meshgrid(tx, ty, tz, indexing="ij")
    outside = (hx != 0) | (hy != 0) | (hz != 0)
    return np.stack([gx[outside], gy[outside], gz[outside]], axis=1)


def akinci_volumes(xb: np.ndarray, kid: int, H: float, box_lo=None, box_hi=None,
                   periodic=()) -> np.ndarray:
    """``V_b = 1 / sum_k W_bk`` over the wall particles (Akinci 2012 Eq. 4); with
    ``periodic`` axes of the domain ``[box_lo, box_hi]``, the sums run over the walls'
    images across its periodic faces too."""
    if len(xb) == 0:
        return np.zeros(0)
    if periodic:
        from ..neighbors.periodic import PeriodicCellList

        cl = PeriodicCellList(xb.min(axis=0) - H, xb.max(axis=0) + H, H, box_lo, box_hi,
                              periodic)
        box = period_box(box_lo, box_hi, periodic)
    else:
        cl = CellList.around(xb, H)
        box = NO_PERIOD
    start, index = cl.build(xb, 0)
    return _volumes(xb, start, index, kid, H, box)


@njit(cache=True, inline="always")
def neighbour_velocity(j, nb, v):
    """Velocity of neighbour j [m/s]; a wall particle (j < nb) is at rest. Its stored
    velocity is loaded and then dropped by a select, not skipped by a branch, so the pair
    loops that call this can vectorize (``kernels.PAIR_FASTMATH``)."""
    wall = j < nb
    wx = v[j, 0]
    wy = v[j, 1]
    wz = v[j, 2]
    return (0.0 if wall else wx), (0.0 if wall else wy), (0.0 if wall else wz)


@njit(cache=True, parallel=True)
def _volumes(xb, start, index, kid, H, box):
    out = np.empty(xb.shape[0])
    for i in prange(xb.shape[0]):
        s = 0.0
        for k in range(start[i], start[i + 1]):
            j = index[k]
            ex, ey, ez = minimum_image(xb[i, 0] - xb[j, 0], xb[i, 1] - xb[j, 1],
                                       xb[i, 2] - xb[j, 2], box)
            s += w(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
        out[i] = 1.0 / s
    return out


def flat_wall_calibration(kid: int, d: float, H: float, layers: int, delta0: float) -> float:
    """Factor on V_b that gives a lattice fluid particle one spacing above a flat wall
    exactly its rest density (see the module docstring)."""
    m = int(np.ceil(H / d)) + 2
    span = np.arange(-2 * m, 2 * m + 1)
    # wall sheets below z = 0, fluid above, all on one lattice of spacing d
    wall = np.array([(a, b, -(k + 0.5)) for a in span for b in span for k in range(layers)]) * d
    vb = akinci_volumes(wall, kid, H)
    centre = np.array([0.0, 0.0, 0.5 * d])
    r_wall = np.linalg.norm(wall - centre, axis=1)
    s_wall = sum(vb[k] * w(kid, float(r), H) for k, r in enumerate(r_wall))
    fl = np.array([(a, b, k + 0.5) for a in range(-m, m + 1) for b in range(-m, m + 1)
                   for k in range(0, m + 1)]) * d
    s_fluid = sum(w(kid, float(r), H) for r in np.linalg.norm(fl - centre, axis=1))
    return (1.0 - s_fluid / delta0) / s_wall
