"""delta-SPH: the density integrated by the continuity equation, with density diffusion.
Not part of the paper sphsolid follows; on only with a ``[physics.delta_sph]`` table.

Why. The paper's density is a sum over the neighbours (Eq. (5)), so a particle at a free
surface, with neighbours on one side only, reads a density below rest: the equation of
state gives it a suction that the shipped scenes clamp at zero
(``physics.pressure.negative_pressure = "clamp"``). The clamp removes the suction a flow
needs as well, and a solid moving through water then feels a drag several times the real
one (docs/validation.md (Added mass by formulation)). Integrating the density in time
instead keeps a free-surface particle at its rest density, so the pressure can be signed.

The continuity equation of Eq. (5). Differentiating ``rho_i = m_i sum_j W_ij`` along the
motion gives the rate the paper's density would change at, so that the number density's
treatment of interfaces (each particle weighs its neighbours with its own mass) carries
over, and the Akinci walls enter as they do in the sum (docs/physics.md (delta-SPH)):

    d rho_i/dt = m_i sum_j (v_i - v_j) . grad_i W_ij + rho0_i sum_b V_b v_i . grad_i W_ib

(``density_model = "standard"`` puts ``m_j`` for ``m_i``: the derivative of Eq. (1)).

Density diffusion. The continuity density carries the acoustic noise of WCSPH unfiltered;
Molteni & Colagrossi 2009 ("A simple procedure to improve the pressure evaluation in
hydrodynamic context using the SPH", Comput. Phys. Commun. 180:861) add a diffusive term,
as DualSPHysics does (Crespo et al. 2015, Comput. Phys. Commun. 187:204):

    D_i = delta h c_i sum_j V_j psi_ij . grad_i W_ij,
    psi_ij = 2 (rho_j - rho_i - (rho_j^H - rho_i^H)) (x_j - x_i) / |x_ij|^2,

with ``h = H/2`` and ``c_i`` the material's sound speed. In a column at rest the density
rises with depth as the hydrostatic pressure does, and plain diffusion would flatten that
profile where the kernel is cut by the free surface; Fourtakas et al. 2019 ("Local uniform
stencil (LUST) boundary condition for arbitrary 3-D boundaries in parallel smoothed
particle hydrodynamics (SPH) models", Comput. Fluids 190:346) diffuse only the departure
from hydrostatic balance, ``rho_j^H - rho_i^H = rho0_i g . (x_j - x_i) / c_i^2``
(``hydrostatic_correction``, on by default; g is the ramped gravity of the step).
Diffusion acts between fluid particles of the same rest density only: across an interface
or a solid's surface the density jumps by design, and walls carry no density.

Time integration. The rate is taken after the integration, at the step's new positions
and velocities (on the step's neighbour lists, as the transport velocity's push is), and
``rho_i += dt D rho_i``: the density moves with the positions, as the symplectic Euler step
moves them. The diffusion, an explicit Laplacian of weight ``delta h c``, limits the step
to ``h / (6 delta c)`` in 3-D (``density_diffusion`` in run.json's ``limited_by``), which
is ``1/(2.4 delta)`` times the acoustic limit at CFL 0.4: it binds only for ``delta > 0.4``.

A new particle (an emitter's) starts at its rest density; checkpoints carry the density.
The clamp of negative pressure still applies if the scene sets it; with this density use
``negative_pressure = "allow"``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import PAIR_FASTMATH, grad_factor, minimum_image
from .body_force import ramped
from .effect import Pass
from .pressure_wcsph import multiphase_stiffness

NO_GRAVITY = np.zeros(3)  # the hydrostatic correction off


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def continuity_rate(kid, H, standard, delta_h, nb, x, v, mass, rest_density, density,
                    volume, kind, c2, g, start, index, rate, box):
    """``rate[i] = d rho_i/dt`` of every moving particle ``i >= nb`` [kg/m^3/s]: the
    continuity equation of Eq. (5) (Eq. (1) where ``standard``) and the diffusion term
    ``delta h c_i sum_j V_j psi_ij . grad_i W_ij`` with ``delta_h = delta h`` and
    ``c_i^2 = c2[i]``. ``g``: gravity for the hydrostatic correction (zeros: none).
    ``box``: the domain's periods (``kernels.period_box``)."""
    n = x.shape[0]
    g0 = g[0]
    g1 = g[1]
    g2 = g[2]
    for q in prange(n - nb):
        i = nb + q
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        ui = v[i, 0]
        vi = v[i, 1]
        wi = v[i, 2]
        mi = mass[i]
        rho0i = rest_density[i]
        rhoi = density[i]
        fluid_i = kind[i] == 0
        hyd = rho0i / c2[i]  # rho^H_j - rho^H_i = hyd * g . (x_j - x_i)
        s_cont = 0.0
        s_diff = 0.0
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            gf = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            # selects on loads made for every pair (j is always a valid index), so that the
            # loop vectorizes (kernels.PAIR_FASTMATH)
            wall = j < nb
            uj = v[j, 0]
            vj = v[j, 1]
            wj = v[j, 2]
            dvx = ui - (0.0 if wall else uj)
            dvy = vi - (0.0 if wall else vj)
            dvz = wi - (0.0 if wall else wj)
            weight = rho0i * volume[j] if wall else (mass[j] if standard else mi)
            s_cont += weight * gf * (dvx * ex + dvy * ey + dvz * ez)
            # diffusion: psi_ij . grad_i W_ij = -2 gf (rho_j - rho_i - (rho^H_j - rho^H_i))
            same = fluid_i & (j >= nb) & (kind[j] == 0) & (rest_density[j] == rho0i)
            dyn = density[j] - rhoi + hyd * (g0 * ex + g1 * ey + g2 * ez)
            s_diff += (-2.0 * gf * dyn * volume[j]) if same else 0.0
        rate[i] = s_cont + delta_h * math.sqrt(c2[i]) * s_diff


@njit(cache=True, parallel=True)
def advance_density(dt, nb, mass, rate, density, volume):
    """``rho_i += dt rate_i`` and ``V_i = m_i / rho_i`` for every moving particle."""
    n = density.shape[0]
    for q in prange(n - nb):
        i = nb + q
        rho = density[i] + dt * rate[i]
        density[i] = rho
        volume[i] = mass[i] / rho


@njit(cache=True, parallel=True)
def sound_speed_squared(nb, rest_density, stiffness_density, c2, out):
    """Each moving particle's ``c_i^2`` [m^2/s^2]: ``c^2`` where every material has the
    sound speed c, ``stiffness_density c^2 / rho0_i`` where all share one stiffness."""
    n = rest_density.shape[0]
    for q in prange(n - nb):
        i = nb + q
        out[i] = c2 if stiffness_density <= 0.0 else stiffness_density * c2 / rest_density[i]


class ContinuityDensity(Pass):
    """After the integration: ``rho += dt d rho/dt`` at the new positions and velocities."""

    name = "continuity_density"

    def __init__(self, standard: bool, delta: float, h: float, c: float,
                 stiffness_density: float, gravity, ramp: float, hydrostatic: bool,
                 c_max: float = 0.0):
        self.standard = bool(standard)
        self.c = float(c)
        self.delta = float(delta)
        self.c_max = max(float(c_max), self.c)  # the fastest material's sound speed
        # delta h c_i = (delta h) sqrt(c_i^2): the kernel takes delta h and each c_i^2
        self.delta_h = float(delta) * float(h)
        self.stiffness_density = float(stiffness_density)
        self.g0 = np.asarray(gravity, dtype=np.float64)
        self.ramp = float(ramp)
        self.hydrostatic = bool(hydrostatic)
        self.rate = np.zeros(0)
        self.c2 = np.zeros(0)

    def gravity(self, t: float) -> np.ndarray:
        return ramped(self.g0, self.ramp, t) if self.hydrostatic else NO_GRAVITY

    def run(self, ctx):
        s = ctx.state
        if self.rate.shape[0] != s.n:
            self.rate = np.zeros(s.n)
            self.c2 = np.ones(s.n)
        sound_speed_squared(s.n_boundary, s.rest_density, self.stiffness_density,
                            self.c * self.c, self.c2)
        continuity_rate(ctx.kernels.gradient, ctx.H, self.standard, self.delta_h,
                        s.n_boundary, s.x, s.v, s.mass, s.rest_density, s.density, s.volume,
                        s.kind, self.c2, self.gravity(ctx.t), ctx.start, ctx.index,
                        self.rate, ctx.box)
        advance_density(ctx.dt, s.n_boundary, s.mass, self.rate, s.density, s.volume)

    def dt_limits(self, ctx, v_max, a_max):
        if self.delta <= 0.0:
            return ()
        return (("density_diffusion", ctx.h / (6.0 * self.delta * self.c_max)),)


def build(scene, asm):
    """The scene's continuity-density pass (``[physics.delta_sph]``)."""
    ds = scene.physics.delta_sph
    stiff, c_max = multiphase_stiffness(scene, asm.c)
    return ContinuityDensity(scene.simulation.density_model == "standard", ds.coefficient,
                             asm.H / 2.0, asm.c, stiff, scene.simulation.gravity,
                             scene.simulation.gravity_ramp, ds.hydrostatic_correction, c_max)
