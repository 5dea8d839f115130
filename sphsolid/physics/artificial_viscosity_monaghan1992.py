"""Artificial viscosity of Monaghan 1992, "Smoothed particle hydrodynamics", Annu. Rev.
Astron. Astrophys. 30:543 (Eq. 4.1 there), the standard damping of WCSPH noise:

    F_i = -sum_j m_i m_j Pi_ij grad_i W_ij,
    Pi_ij = -nu_ij min(v_ij . x_ij, 0) / (r_ij^2 + 0.01 h^2),   nu_ij = 2 alpha h c / (rho_i + rho_j),

with h = H/2 the smoothing length and c the speed of sound. It acts only between
approaching particles, is antisymmetric in i, j (momentum is conserved) and amounts to a
kinematic viscosity of about ``alpha h c / 10`` in 3D (docs/physics.md (Viscosity)). Walls act as
particles of mass ``rho0_i V_b`` at rest with the fluid's rest density.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, PAIR_FASTMATH, grad_factor, minimum_image
from .boundary_akinci2012 import neighbour_velocity
from .effect import Effect, Pass


@njit(cache=True, inline="always")
def viscosity_pair(rhoi, rho0i, j, nb, vx, r2, nu0, eps, mass, density, volume):
    """m_j Pi_ij for an approaching pair (vx = v_ij . x_ij < 0); nu0 = 2 alpha h c;
    ``rhoi``/``rho0i``: particle i's density and rest density. Selects on loads made for
    every pair, not branches, so that the pair loops vectorize (``kernels.PAIR_FASTMATH``);
    a wall weighs rho0_i V_b and has rho0_i."""
    wall = j < nb
    mj = mass[j]
    rhoj = density[j]
    mj = rho0i * volume[j] if wall else mj
    rhoj = rho0i if wall else rhoj
    return mj * (-(nu0 / (rhoi + rhoj)) * vx / (r2 + eps))


@njit(cache=True, inline="always")
def approach(vi0, vi1, vi2, j, nb, v, ex, ey, ez):
    """v_ij . x_ij for v_i = (vi0, vi1, vi2) (a wall is at rest)."""
    wx, wy, wz = neighbour_velocity(j, nb, v)
    return (vi0 - wx) * ex + (vi1 - wy) * ey + (vi2 - wz) * ez


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _artificial_viscosity_force(kid, H, alpha, c, nb, x, v, mass, density, rest_density,
                                volume, start, index, force, box):
    n = x.shape[0]
    h = 0.5 * H
    eps = 0.01 * h * h
    nu0 = 2.0 * alpha * h * c
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        # particle i's fields as scalars: the vectorized loop then holds them in registers
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        rhoi = density[i]
        rho0i = rest_density[i]
        for k in range(start[q], start[q + 1]):
            # unsigned (see kernels.py); i itself included: g = 0 and v_ii . x_ii = 0 give
            # it weight 0
            j = np.uint32(index[k])
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            vx = approach(vi0, vi1, vi2, j, nb, v, ex, ey, ez)
            r2 = ex * ex + ey * ey + ez * ez
            g = grad_factor(kid, math.sqrt(r2), H)
            s = viscosity_pair(rhoi, rho0i, j, nb, vx, r2, nu0, eps, mass, density,
                               volume) * g
            s = s if vx < 0.0 else 0.0  # receding pairs: weight 0 (a select, not a branch)
            fx += s * ex
            fy += s * ey
            fz += s * ez
        mi = mass[i]
        force[i, 0] -= mi * fx
        force[i, 1] -= mi * fy
        force[i, 2] -= mi * fz


def artificial_viscosity_force(kid, H, alpha, c, nb, x, v, mass, density, rest_density,
                               volume, start, index, force, box=NO_PERIOD):
    """Adds the artificial viscosity force of every moving particle to ``force``.
    ``box``: the domain's periods (``kernels.period_box``; default: no axis wraps)."""
    _artificial_viscosity_force(kid, H, alpha, c, nb, x, v, mass, density, rest_density,
                                volume, start, index, force, box)


class ArtificialViscosity(Pass):
    name = "artificial_viscosity"

    def __init__(self, alpha: float, c: float):
        self.alpha = float(alpha)
        self.c = float(c)

    def run(self, ctx):
        s = ctx.state
        artificial_viscosity_force(ctx.kernels.gradient, ctx.H, self.alpha, self.c,
                                   s.n_boundary, s.x, s.v, s.mass, s.density, s.rest_density,
                                   s.volume, ctx.start, ctx.index, s.force, box=ctx.box)

    def dt_limits(self, ctx, v_max, a_max):
        # effective nu = alpha h c / 10 (docs/physics.md (Time step)) under the viscous limit
        nu = self.alpha * ctx.h * self.c / 10.0
        if nu > 0.0:
            return (("viscous", ctx.rule.viscous_factor * ctx.h * ctx.h / nu),)
        return ()


# the base c even with same_stiffness, where the light phase's own sound speed is c
# sqrt(rho_max / rho_min): the damping there is that much weaker than Monaghan's for that
# phase (the hard cases with same_stiffness run with it: tests/physics/test_hard_cases.py)
EFFECT = Effect(
    "artificial_viscosity", passes={"artificial_viscosity": "forces"},
    table="physics.artificial_viscosity", requires=("density",),
    build=lambda scene, asm, earlier: [
        ArtificialViscosity(scene.physics.artificial_viscosity.alpha, asm.c)],
    reads=("x", "v", "mass", "density", "rest_density", "volume"), writes=("force",),
    context_reads=("start", "index"), doc="Monaghan 1992 artificial viscosity")
