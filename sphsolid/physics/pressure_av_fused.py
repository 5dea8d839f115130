"""One neighbour traversal for the pressure force (paper Eq. (6), ``pressure_wcsph``) and
Monaghan's artificial viscosity (``artificial_viscosity_monaghan1992``).

Not a model of its own: the pair terms are the two modules' (``pressure_pair``,
``approach``, ``viscosity_pair``, written out in the loop: see there), summed into
separate accumulators and applied in the same order as the two passes apply them, so the
forces equal those of running both passes to round-off (a relative 4e-14; not bit for
bit, because LLVM vectorizes the loop bodies, ``kernels.PAIR_FASTMATH``, with other fused
multiply-adds: ``tests/unit/test_pressure.py``). What it saves is the second pass over the neighbour
lists: loading the neighbours, their positions and the kernel gradient once instead of
twice. The step uses it whenever a scene has both effects and the plain pair pressure
(:data:`FUSION`); the viscosity then follows the two, where otherwise it comes between
them (a different order of summation).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, PAIR_FASTMATH, _R_EPS, dw, minimum_image
from ..neighbors.cell_list import row_blocks
from .artificial_viscosity_monaghan1992 import ArtificialViscosity
from .boundary_akinci2012 import neighbour_velocity
from .effect import Fusion, Pass
from .pressure_wcsph import PressureForce


def pressure_and_viscosity_force(kid, H, alpha, c, nb, x, v, mass, density, rest_density,
                                 volume, pressure, start, index, force, blocks=None,
                                 box=NO_PERIOD):
    """Adds both forces of every moving particle ``i >= nb`` to ``force``. ``blocks``: the
    rows per thread (``neighbors.row_blocks(start)``, made here if not given); the results
    do not depend on them. ``box``: the domain's periods (``kernels.period_box``; default:
    no axis wraps)."""
    if blocks is None:
        blocks = row_blocks(start)
    _fused_rows(kid, H, alpha, c, nb, x, v, mass, density, rest_density, volume, pressure,
                start, index, blocks, force, box)


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _fused_rows(kid, H, alpha, c, nb, x, v, mass, density, rest_density, volume, pressure,
                start, index, blocks, force, box):
    h = 0.5 * H
    eps = 0.01 * h * h
    nu0 = 2.0 * alpha * h * c
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            i = nb + q
            px = 0.0
            py = 0.0
            pz = 0.0
            ax = 0.0
            ay = 0.0
            az = 0.0
            pi = pressure[i]
            # particle i's fields as scalars: the vectorized loop then holds them in registers,
            # which is faster than reading them in the loop
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            vi0 = v[i, 0]
            vi1 = v[i, 1]
            vi2 = v[i, 2]
            rhoi = density[i]
            rho0i = rest_density[i]
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])  # unsigned: see kernels.py
                ex = xi - x[j, 0]
                ey = yi - x[j, 1]
                ez = zi - x[j, 2]
                ex, ey, ez = minimum_image(ex, ey, ez, box)
                r2 = ex * ex + ey * ey + ez * ez
                # the pair terms of pressure_pair, approach and viscosity_pair, and
                # kernels.grad_factor, written out here with each neighbour field loaded once
                # and i itself (r = 0) given g = 0 by selects: called through those helpers
                # the loop is slower, with the same sums to 4e-16. ``tests/unit/test_pressure.py``
                # holds it to the two passes.
                r = math.sqrt(r2)
                near = r < _R_EPS * H
                d = dw(kid, r, H)
                wall = j < nb
                mj = mass[j]
                rhoj = density[j]
                vj = volume[j]
                mj = rho0i * vj if wall else mj  # a wall weighs rho0_i V_b, has rho0_i
                rhoj = rho0i if wall else rhoj
                a = rhoi + rhoj
                b = r2 + eps
                g = d / (H if near else r)
                g = 0.0 if near else g
                pj = pressure[j]
                pj = pi if wall else pj  # wall: mirrored pressure P_b = P_i
                sp = vj * (pi + pj) * g
                px += sp * ex
                py += sp * ey
                pz += sp * ez
                wx, wy, wz = neighbour_velocity(j, nb, v)  # a wall is at rest
                vx = (vi0 - wx) * ex + (vi1 - wy) * ey + (vi2 - wz) * ez
                sv = mj * (-(nu0 / a) * vx / b) * g  # m_j Pi_ij grad_factor
                sv = 0.0 if near else sv
                # receding pairs (vx >= 0) get weight 0 by a select, not a branch that goes
                # either way (faster, the same sums)
                sv = sv if vx < 0.0 else 0.0
                ax += sv * ex
                ay += sv * ey
                az += sv * ez
            vi = volume[i]
            force[i, 0] -= vi * px
            force[i, 1] -= vi * py
            force[i, 2] -= vi * pz
            mi = mass[i]
            force[i, 0] -= mi * ax
            force[i, 1] -= mi * ay
            force[i, 2] -= mi * az


class PressureAndArtificialViscosity(Pass):
    """The pressure and artificial-viscosity forces in one traversal of the neighbour lists
    (the two passes one after the other, to round-off)."""

    name = "pressure_and_artificial_viscosity"

    def __init__(self, pressure: PressureForce, av: ArtificialViscosity):
        self.pressure = pressure
        self.av = av

    def run(self, ctx):
        s = ctx.state
        pressure_and_viscosity_force(ctx.kernels.gradient, ctx.H, self.av.alpha, self.av.c,
                                     s.n_boundary, s.x, s.v, s.mass, s.density,
                                     s.rest_density, s.volume, s.pressure, ctx.start,
                                     ctx.index, s.force, ctx.blocks, box=ctx.box)

    def dt_limits(self, ctx, v_max, a_max):
        return (tuple(self.pressure.dt_limits(ctx, v_max, a_max))
                + tuple(self.av.dt_limits(ctx, v_max, a_max)))


#: the costliest pair of force loops, in one traversal; the density-weighted pressure
#: (a subclass) is not fused
FUSION = Fusion(PressureAndArtificialViscosity.name, PressureForce, ArtificialViscosity,
                PressureAndArtificialViscosity)
