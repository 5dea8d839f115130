"""Physical viscosity, paper Eq. (7) (after Müller et al. 2003, Eq. (14)):

    F_i = V_i sum_j (mu_i + mu_j)/2 V_j (v_j - v_i) lap W_ij,

with ``mu = rho0 * nu`` from each material's kinematic viscosity [Pa s]. The Laplacian
weight comes from the kernel set (Müller's viscosity kernel, or Brookshaw's gradient form
for the cubic spline; both positive, see ``kernels.laplacian``). The pair term is
antisymmetric, so linear momentum is conserved. Walls are at rest and take the fluid
particle's own viscosity (no-slip).
"""
from __future__ import annotations

import math

from numba import njit, prange

from ..kernels import laplacian


@njit(cache=True, parallel=True)
def viscosity_force(lap_kid, grad_kid, H, nb, x, v, volume, viscosity, start, index, force):
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        mui = viscosity[i]
        for k in range(start[q], start[q + 1]):
            j = index[k]
            if j == i:
                continue
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            lap = laplacian(lap_kid, grad_kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            if j < nb:
                s = mui * volume[j] * lap  # wall at rest, mu_b = mu_i
                fx -= s * v[i, 0]
                fy -= s * v[i, 1]
                fz -= s * v[i, 2]
            else:
                s = 0.5 * (mui + viscosity[j]) * volume[j] * lap  # Eq. (7)
                fx += s * (v[j, 0] - v[i, 0])
                fy += s * (v[j, 1] - v[i, 1])
                fz += s * (v[j, 2] - v[i, 2])
        vi = volume[i]
        force[i, 0] += vi * fx
        force[i, 1] += vi * fy
        force[i, 2] += vi * fz
