"""One neighbour traversal for the pressure force (paper Eq. (6), ``pressure_wcsph``) and
Monaghan's artificial viscosity (``artificial_viscosity_monaghan1992``).

Not a model of its own: the pair terms are the two modules' (``pressure_pair``,
``approach``, ``viscosity_pair``), summed into separate accumulators and applied in the
same order as the two passes apply them, so the forces equal those of running both
passes to round-off (a relative 4e-14; not bit for bit, because LLVM vectorizes the loop
bodies, ``kernels.PAIR_FASTMATH``, with other fused multiply-adds:
``tests/test_pressure.py``). What it saves is the second pass over the neighbour
lists: loading the neighbours, their positions and the kernel gradient once instead of
twice. The step uses it whenever a scene has both effects.
"""
from __future__ import annotations

import math

from numba import njit, prange

from ..kernels import PAIR_FASTMATH, grad_factor
from .artificial_viscosity_monaghan1992 import approach, viscosity_pair
from .pressure_wcsph import pressure_pair


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def pressure_and_viscosity_force(kid, H, alpha, c, nb, x, v, mass, density, rest_density,
                                 volume, pressure, start, index, force):
    n = x.shape[0]
    h = 0.5 * H
    eps = 0.01 * h * h
    nu0 = 2.0 * alpha * h * c
    for q in prange(n - nb):
        i = nb + q
        px = 0.0
        py = 0.0
        pz = 0.0
        ax = 0.0
        ay = 0.0
        az = 0.0
        pi = pressure[i]
        # particle i's fields as scalars: the vectorized loop then holds them in registers
        # (measured 12% faster than reading them in the loop)
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        rhoi = density[i]
        rho0i = rest_density[i]
        for k in range(start[q], start[q + 1]):
            j = index[k]
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            r2 = ex * ex + ey * ey + ez * ez
            g = grad_factor(kid, math.sqrt(r2), H)
            s = pressure_pair(j, nb, pi, volume, pressure)
            px += s * g * ex
            py += s * g * ey
            pz += s * g * ez
            # every pair, receding ones (vx >= 0) and i itself (g = 0) with weight 0: a
            # select instead of a branch that goes either way (15% faster, same sums)
            vx = approach(vi0, vi1, vi2, j, nb, v, ex, ey, ez)
            s = viscosity_pair(rhoi, rho0i, j, nb, vx, r2, nu0, eps, mass, density,
                               volume) * g
            s = s if vx < 0.0 else 0.0
            ax += s * ex
            ay += s * ey
            az += s * ez
        vi = volume[i]
        force[i, 0] -= vi * px
        force[i, 1] -= vi * py
        force[i, 2] -= vi * pz
        mi = mass[i]
        force[i, 0] -= mi * ax
        force[i, 1] -= mi * ay
        force[i, 2] -= mi * az
