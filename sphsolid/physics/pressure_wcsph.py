"""Weakly compressible SPH pressure: equation of state and the pressure force, paper Eq. (6).

Equation of state (docs/physics.md (Pressure)):

* ``linear`` (the paper, after Müller et al. 2003): ``P = k (rho - rho0_i)`` with
  ``k = c^2`` shared by all phases;
* ``tait`` (Becker & Teschner 2007, "Weakly compressible SPH for free surface flows",
  SCA 2007): ``P = B_i ((rho/rho0_i)^gamma - 1)``, ``B_i = rho0_i c^2 / gamma``.

Negative pressure policy: ``clamp`` (default) sets ``P = max(P, 0)``: at a free surface
the kernel deficiency makes rho < rho0, and signed pressure there pulls particles into
clumps (tensile instability, docs/physics.md (Pressure)). ``allow`` keeps the signed value.

Pressure force. The printed Eq. (6), ``F_i = -V_i sum_j V_j (P_i + P_j)/(2 rho_j) grad W``,
is not a force: V_j already holds 1/rho_j, so its unit is N m^3/kg (docs/physics.md (Pressure)).
Dropping the extra 1/rho_j gives ``-V_i sum_j V_j (P_i+P_j)/2 grad W``, and that form
still carries Müller's 1/2: ``sum_j V_j (P_i + P_j) grad_i W_ij`` is the SPH estimate of
grad P (the P_i part sums to ~0), so the /2 halves the pressure gradient and a still
tank would settle at twice its hydrostatic pressure. We therefore use

    F_i = -V_i sum_j V_j (P_i + P_j) grad_i W_ij,

which is the consistent force (``tests/unit/test_pressure.py`` checks -grad P on a lattice),
antisymmetric in i, j (momentum is conserved) and, with V = 1/delta, the Solenthaler &
Pajarola 2008 / Hu & Adams form. Walls mirror the pressure of the fluid particle
(P_b = P_i, Akinci et al. 2012 as in SPlisHSPlasH's WCSPH): ``-2 V_i P_i V_b grad W``.

Pair pressure between two fluids (``physics.pressure.interface = "density_weighted"``;
:func:`pressure_force_density_weighted`). ``(P_i + P_j)/2`` makes a particle
feel its neighbour's pressure at full weight: a 1 kg/m^3 particle next to water takes the
water's pressure noise (a few hundred Pa) divided by its own density, 1000 times the
water's own acceleration (measured: up to 1.6e3 m/s^2 at t = 0.01 s, 11.5 m/s and 27%
compression in 0.15 s; tests/physics/test_hard_cases.py::test_two_fluids_1_to_1000). Between two
fluids of different rest density we use instead the density-weighted inter-particle
pressure of Adami, Hu & Adams 2013 ("A transport-velocity formulation for smoothed
particle hydrodynamics", JCP 241:292, Eq. (7); the multi-phase pair form with particle
volumes goes back to Hu & Adams 2006, "A multi-phase SPH method for macroscopic and
mesoscopic flows", JCP 213:844)

    P_ij = (rho_j P_i + rho_i P_j) / (rho_i + rho_j),
    F_i  = -V_i sum_j V_j 2 P_ij grad_i W_ij,

so that both particles of a pair feel mostly the lighter one's pressure: the heavier
one's enters in proportion rho_light / rho_heavy (1/1000 at 1:1000). With one sound
speed for every material it is the acoustic interface pressure (Z_j P_i + Z_i P_j) /
(Z_i + Z_j), Z = rho c, of a linearised Riemann problem at rest. For rho_i = rho_j it is
(P_i + P_j)/2: the force above, unchanged. The pair force stays antisymmetric (momentum
is conserved exactly), but each pair term departs from the mean's by -(P_i - P_j)(rho_i
- rho_j)/(rho_i + rho_j), which no internal energy of the number density accounts for,
so energy is not conserved to the same degree: measured +0.47 to +0.59% of E_ref over 1 s at 1:10, 1:100 and 1:1000 (the mean:
+0.23 to +0.77%; tests/physics/test_hard_cases.py::test_two_fluids_long). At 1:1000 that holds
for most starts only: from the lattice displaced by 1e-9 d, 2 of 21 seeds blow up within
the second (the light fluid mixes into the water; test_hard_cases.py's
test_two_fluids_long_1_to_1000_* and the note above them). It is not the default:
at 1:10 on tests/physics/test_validation.py's slab (d = 0.02 m) the light fluid's rms speed is
0.148 m/s against the mean's 0.121 (at d = 0.01 m 0.084 against 0.086).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, PAIR_FASTMATH, grad_factor, minimum_image
from .effect import Effect, Pass

LINEAR = 0
TAIT = 1
EOS_MODELS = {"linear": LINEAR, "tait": TAIT}


@njit(cache=True, parallel=True)
def equation_of_state(eos, c2, gamma, clamp, nb, density, rest_density, pressure,
                      stiffness_density=0.0):
    """P_i from rho_i. ``stiffness_density`` <= 0: every material has the sound speed c
    (the paper's P = k (rho - rho0), stiffness rho0 c^2 per material); > 0: every
    material has the stiffness ``stiffness_density * c^2`` (``multiphase =
    "same_stiffness"``), P = stiffness_density c^2 (rho/rho0 - 1)."""
    n = density.shape[0]
    for q in prange(n - nb):
        i = nb + q
        rho0 = rest_density[i]
        if stiffness_density > 0.0:
            if eos == LINEAR:
                p = stiffness_density * c2 * (density[i] / rho0 - 1.0)
            else:
                p = stiffness_density * c2 / gamma * ((density[i] / rho0) ** gamma - 1.0)
        elif eos == LINEAR:
            p = c2 * (density[i] - rho0)
        else:
            p = rho0 * c2 / gamma * ((density[i] / rho0) ** gamma - 1.0)
        if clamp and p < 0.0:
            p = 0.0  # negative-pressure policy "clamp" (see module docstring)
        pressure[i] = p


@njit(cache=True, inline="always")
def pressure_pair(j, nb, pi, volume, pressure):
    """The pair factor of F_i = -V_i sum_j s_ij grad_i W_ij. A select on loads made for
    every pair (j is always a valid index), not a branch, so that the pair loops vectorize
    (``kernels.PAIR_FASTMATH``)."""
    pj = pressure[j]
    pj = pi if j < nb else pj  # wall: mirrored pressure P_b = P_i
    return volume[j] * (pi + pj)  # Eq. (6), consistent factor


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _pressure_force(kid, H, nb, x, volume, pressure, start, index, force, box):
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        pi = pressure[i]
        xi = x[i, 0]  # i's position as scalars (registers in the vectorized loop)
        yi = x[i, 1]
        zi = x[i, 2]
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            s = pressure_pair(j, nb, pi, volume, pressure)
            fx += s * g * ex
            fy += s * g * ey
            fz += s * g * ez
        vi = volume[i]
        force[i, 0] -= vi * fx
        force[i, 1] -= vi * fy
        force[i, 2] -= vi * fz


def pressure_force(kid, H, nb, x, volume, pressure, start, index, force, box=NO_PERIOD):
    """Adds the pressure force of every moving particle to ``force``. ``box``: the
    domain's periods (``kernels.period_box``; default: no axis wraps)."""
    _pressure_force(kid, H, nb, x, volume, pressure, start, index, force, box)


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _pressure_force_density_weighted(kid, H, nb, x, volume, pressure, rest_density, kind,
                                     start, index, force, box):
    """Eq. (6) with the density-weighted pair pressure between two fluids of different rest
    density (module docstring); every other pair as :func:`pressure_force`."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        pi = pressure[i]
        rhoi = rest_density[i]
        fluid_i = kind[i] == 0
        xi = x[i, 0]  # i's position as scalars (registers in the vectorized loop)
        yi = x[i, 1]
        zi = x[i, 2]
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            rhoj = rest_density[j]
            pj = pressure[j]
            # Adami et al. 2013 Eq. (7), weighted by the rest densities rho0, not the
            # current ones: these are the phases' acoustic impedances rho0 c (one c),
            # within the WCSPH compression (~1%) of Adami's current densities, and a
            # same-material pair keeps (P_i + P_j)/2 (the other select).
            # V_i V_j, not Adami's (V_i^2 + V_j^2)/2 (his Eq. (8)): the paper's Eq. (6)
            # volume form, so the one-phase limit is Eq. (6) to round-off; both are the
            # same to within V_i - V_j, and measured alike on the 1:1000 case.
            # Fluid pairs only: a solid's traction is its EOS pressure plus its elastic
            # stress, which this weighting would not see (measured with it on every
            # pair: the 1:100 light solid gains 11.7% energy instead of 0.3% in 0.06 s,
            # and with same_stiffness reaches 3.2 m/s instead of 0.5 m/s).
            # Both factors, then a select (& not `and`: no branch), so the loop vectorizes.
            two_fluids = (j >= nb) & (rhoj != rhoi) & fluid_i & (kind[j] == 0)
            sw = volume[j] * 2.0 * (rhoj * pi + rhoi * pj) / (rhoi + rhoj)
            sm = pressure_pair(j, nb, pi, volume, pressure)  # walls and Eq. (6) pairs
            s = sw if two_fluids else sm
            fx += s * g * ex
            fy += s * g * ey
            fz += s * g * ez
        vi = volume[i]
        force[i, 0] -= vi * fx
        force[i, 1] -= vi * fy
        force[i, 2] -= vi * fz


def pressure_force_density_weighted(kid, H, nb, x, volume, pressure, rest_density, kind,
                                    start, index, force, box=NO_PERIOD):
    """Adds the density-weighted pressure force of every moving particle to ``force``.
    ``box``: the domain's periods (``kernels.period_box``; default: no axis wraps)."""
    _pressure_force_density_weighted(kid, H, nb, x, volume, pressure, rest_density, kind,
                                     start, index, force, box)


class EquationOfState(Pass):
    name = "eos"

    def __init__(self, eos: str, c: float, gamma: float, clamp: bool,
             stiffness_density: float = 0.0):
        self.eos = EOS_MODELS[eos]
        self.c2 = c * c
        self.gamma = float(gamma)
        self.clamp = bool(clamp)
        self.stiffness_density = float(stiffness_density)

    def run(self, ctx):
        s = ctx.state
        equation_of_state(self.eos, self.c2, self.gamma, self.clamp, s.n_boundary, s.density,
                          s.rest_density, s.pressure, self.stiffness_density)


class PressureForce(Pass):
    name = "pressure"

    def __init__(self, c: float):
        self.c = float(c)

    def run(self, ctx):
        s = ctx.state
        pressure_force(ctx.kernels.gradient, ctx.H, s.n_boundary, s.x, s.volume, s.pressure,
                       ctx.start, ctx.index, s.force, box=ctx.box)

    def dt_limits(self, ctx, v_max, a_max):
        # the graphics form of this limit also divides by c (1 + 0.6 alpha): left out, as
        # in PySPH's cfl h / (c + v) (docs/physics.md (Time step)). At the shipped
        # alpha <= 0.1 that factor is at most 6%; at large alpha the artificial viscosity's
        # own viscous limit binds (alpha > 3.1); the hard cases at alpha = 2
        # (tests/physics/test_hard_cases.py) run at up to 2.2x that form's step and stay
        # stable.
        return (("acoustic_cfl", ctx.rule.cfl * ctx.h / (self.c + v_max)),)


class PressureForceDensityWeighted(PressureForce):
    """Eq. (6) with Adami et al. 2013's density-weighted pair pressure between fluids of
    different rest density (``physics.pressure.interface``); built only for scenes with
    two or more fluid densities, so one-fluid scenes run :class:`PressureForce`."""

    def run(self, ctx):
        s = ctx.state
        pressure_force_density_weighted(ctx.kernels.gradient, ctx.H, s.n_boundary, s.x,
                                        s.volume, s.pressure, s.rest_density, s.kind,
                                        ctx.start, ctx.index, s.force, box=ctx.box)


def used_materials(scene) -> set:
    """The names of the materials the scene's bodies and emitters are made of."""
    return {b.material for b in scene.bodies} | {e.material for e in scene.emitters}


def multiphase_stiffness(scene, c: float) -> tuple[float, float]:
    """(``stiffness_density`` of :func:`equation_of_state`, the fastest sound speed [m/s]):
    ``(0, c)`` where every material has the sound speed c; with ``multiphase =
    "same_stiffness"`` and two or more densities, one stiffness ``rho_max c^2`` for all, so
    the lightest material's sound speed is ``c sqrt(rho_max / rho_min)``, and it sets the
    acoustic limit."""
    used = used_materials(scene)
    rho = [m.density for m in scene.materials if m.name in used]
    if scene.physics.pressure.multiphase == "same_stiffness" and len(set(rho)) > 1:
        return max(rho), c * math.sqrt(max(rho) / min(rho))
    return 0.0, c


def build(scene, asm, earlier):
    """The equation of state and the pressure force of the scene's materials."""
    pr = scene.physics.pressure
    c = asm.c
    used = used_materials(scene)
    stiff, c_fast = multiphase_stiffness(scene, c)
    eos = EquationOfState(pr.eos, c, pr.tait_exponent, pr.negative_pressure == "clamp", stiff)
    fluid_rho = {m.density for m in scene.materials if m.name in used and m.kind == "fluid"}
    if pr.interface == "density_weighted" and len(fluid_rho) > 1:
        return [eos, PressureForceDensityWeighted(c_fast)]
    return [eos, PressureForce(c_fast)]


EFFECT = Effect(
    "pressure", passes={"eos": "eos", "pressure": "forces"}, table="physics.pressure",
    when=lambda scene, asm: scene.physics.pressure.model == "wcsph", build=build,
    requires=("density",),
    reads=("x", "volume", "density", "rest_density", "pressure", "kind"),
    writes=("pressure", "force"), context_reads=("start", "index"),
    doc="WCSPH equation of state and pressure force, Eq. (6)")
