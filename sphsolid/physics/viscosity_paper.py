"""Physical viscosity, paper Eq. (7) (after Müller et al. 2003, Eq. (14)):

    F_i = V_i sum_j (mu_i + mu_j)/2 V_j (v_j - v_i) lap W_ij,

with ``mu = rho0 * nu`` from each material's kinematic viscosity [Pa s]. The Laplacian
weight comes from the kernel set (Müller's viscosity kernel, or Brookshaw's gradient form
for the cubic spline; both positive, see ``kernels.laplacian``). The pair term is
antisymmetric, so linear momentum is conserved. Walls are at rest and take the fluid
particle's own viscosity (no-slip).

Time-step limit (``dt <= 0.125 h^2 / nu``, Morris et al. 1997; docs/physics.md (Time step)).
Between materials Eq. (7) gives particle i of material a next to b the pair viscosity
``(mu_a + mu_b) / 2`` on i's density, an effective kinematic viscosity
``(mu_a + mu_b) / (2 rho_a)``, which for the light side of an interface exceeds both
materials' own nu (1:10 at equal nu: 5.5 nu; 1:1000: 500 nu). The limit takes the largest
of these over the materials present (:func:`max_effective_viscosity`), not the largest
material nu: at that, a light particle moving in heavy water gained speed every step
(``tests/unit/test_time_step_limits.py``).

The pair force runs along ``v_j - v_i``, not along ``x_ij``: it conserves linear momentum
but not angular momentum, and it damps a rigid rotation, which a central (Morris-type)
form would not. That is the paper's (and Müller 2003's) form, kept; the Monaghan
artificial viscosity, which acts along ``x_ij``, conserves both.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, PAIR_FASTMATH, laplacian, minimum_image
from .boundary_akinci2012 import neighbour_velocity
from .effect import Effect, Pass


def max_effective_viscosity(rest_density, mu) -> float:
    """The largest effective kinematic viscosity [m^2/s] that Eq. (7) gives a particle:
    ``max over a, b of (mu_a + mu_b) / (2 rho_a)`` over the materials present (rest
    densities [kg/m^3] and dynamic viscosities [Pa s]), ``a == b`` (nu_a, and a wall,
    which takes the particle's own mu) included; 0 for no material."""
    rho = np.asarray(rest_density, dtype=np.float64)
    mu = np.asarray(mu, dtype=np.float64)
    if rho.size == 0:
        return 0.0
    return float(np.max((mu[:, None] + mu[None, :]) / (2.0 * rho[:, None])))


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _viscosity_force(lap_kid, grad_kid, H, nb, x, v, volume, viscosity, start, index, force,
                     box):
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        mui = viscosity[i]
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        for k in range(start[q], start[q + 1]):
            # every pair, then selects (no branch: the loop vectorizes, PAIR_FASTMATH); i
            # itself adds s (v_i - v_i) = 0
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            lap = laplacian(lap_kid, grad_kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            muj = viscosity[j]
            muj = mui if j < nb else muj  # wall: mu_b = mu_i, at rest
            wx, wy, wz = neighbour_velocity(j, nb, v)
            s = 0.5 * (mui + muj) * volume[j] * lap  # Eq. (7)
            fx += s * (wx - vi0)
            fy += s * (wy - vi1)
            fz += s * (wz - vi2)
        vi = volume[i]
        force[i, 0] += vi * fx
        force[i, 1] += vi * fy
        force[i, 2] += vi * fz


def viscosity_force(lap_kid, grad_kid, H, nb, x, v, volume, viscosity, start, index, force,
                    box=NO_PERIOD):
    """Adds the viscous force of every moving particle to ``force``. ``box``: the
    domain's periods (``kernels.period_box``; default: no axis wraps)."""
    _viscosity_force(lap_kid, grad_kid, H, nb, x, v, volume, viscosity, start, index, force,
                     box)


class Viscosity(Pass):
    name = "viscosity"

    def __init__(self, nu_max: float):
        self.nu_max = float(nu_max)

    def run(self, ctx):
        s = ctx.state
        viscosity_force(ctx.kernels.laplacian, ctx.kernels.gradient, ctx.H, s.n_boundary, s.x,
                        s.v, s.volume, s.viscosity, ctx.start, ctx.index, s.force,
                        box=ctx.box)

    def dt_limits(self, ctx, v_max, a_max):
        # nu_max: the largest effective kinematic viscosity (mu_a + mu_b) / (2 rho_a) of
        # Eq. (7) over the materials present (max_effective_viscosity); it does not bind
        # in any shipped scene (duck_float: 2e-3 s against the acoustic 1.8e-4 s).
        if self.nu_max > 0.0:
            return (("viscous", ctx.rule.viscous_factor * ctx.h * ctx.h / self.nu_max),)
        return ()


EFFECT = Effect(
    "viscosity", passes={"viscosity": "forces"}, table="physics.viscosity",
    build=lambda scene, asm, earlier: [Viscosity(asm.nu_max)], requires=("density",),
    reads=("x", "v", "volume", "viscosity"), writes=("force",),
    context_reads=("start", "index"), doc="physical viscosity, Eq. (7)")
