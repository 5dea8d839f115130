"""Artificial viscosity of Monaghan 1992, "Smoothed particle hydrodynamics", Annu. Rev.
Astron. Astrophys. 30:543 (Eq. 4.1 there), the standard damping of WCSPH noise:

    F_i = -sum_j m_i m_j Pi_ij grad_i W_ij,
    Pi_ij = -nu_ij min(v_ij . x_ij, 0) / (r_ij^2 + 0.01 h^2),   nu_ij = 2 alpha h c / (rho_i + rho_j),

with h = H/2 the smoothing length and c the speed of sound. It acts only between
approaching particles, is antisymmetric in i, j (momentum is conserved) and amounts to a
kinematic viscosity of about ``alpha h c / 10`` in 3D (physics.md §4.2). Walls act as
particles of mass ``rho0_i V_b`` at rest with the fluid's rest density.
"""
from __future__ import annotations

import math

from numba import njit, prange

from ..kernels import grad_factor


@njit(cache=True, inline="always")
def viscosity_pair(i, j, nb, vx, r2, nu0, eps, mass, density, rest_density, volume):
    """m_j Pi_ij for an approaching pair (vx = v_ij . x_ij < 0); nu0 = 2 alpha h c."""
    if j < nb:
        mj = rest_density[i] * volume[j]
        rho_sum = density[i] + rest_density[i]
    else:
        mj = mass[j]
        rho_sum = density[i] + density[j]
    return mj * (-(nu0 / rho_sum) * vx / (r2 + eps))


@njit(cache=True, inline="always")
def approach(i, j, nb, v, ex, ey, ez):
    """v_ij . x_ij (a wall is at rest)."""
    if j < nb:
        return v[i, 0] * ex + v[i, 1] * ey + v[i, 2] * ez
    return (v[i, 0] - v[j, 0]) * ex + (v[i, 1] - v[j, 1]) * ey + (v[i, 2] - v[j, 2]) * ez


@njit(cache=True, parallel=True)
def artificial_viscosity_force(kid, H, alpha, c, nb, x, v, mass, density, rest_density, volume,
                               start, index, force):
    n = x.shape[0]
    h = 0.5 * H
    eps = 0.01 * h * h
    nu0 = 2.0 * alpha * h * c
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for k in range(start[q], start[q + 1]):
            j = index[k]
            if j == i:
                continue
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            vx = approach(i, j, nb, v, ex, ey, ez)
            r2 = ex * ex + ey * ey + ez * ez
            g = grad_factor(kid, math.sqrt(r2), H)
            s = viscosity_pair(i, j, nb, vx, r2, nu0, eps, mass, density, rest_density,
                               volume) * g
            s = s if vx < 0.0 else 0.0  # receding pairs: weight 0 (a select, not a branch)
            fx += s * ex
            fy += s * ey
            fz += s * ez
        mi = mass[i]
        force[i, 0] -= mi * fx
        force[i, 1] -= mi * fy
        force[i, 2] -= mi * fz
