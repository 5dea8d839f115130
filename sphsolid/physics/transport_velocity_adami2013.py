"""Transport-velocity formulation: Adami, Hu & Adams 2013, "A transport-velocity
formulation for smoothed particle hydrodynamics", JCP 241:292 (Eqs. 10-11, 13-14). Not
part of the paper sphsolid follows: a low-dissipation option for flows without a free
surface, on only with a ``[physics.transport_velocity]`` table.

Why. With the paper's pressure force (Eq. (6)) a region of negative pressure pulls
particles together, and they pair up (the tensile instability): in a Taylor-Green vortex
at Re = 100, started on a lattice with ``negative_pressure = "allow"``, the mean density
rises by 4% within 0.1 s and the kinetic energy decays several times faster than the
viscosity alone would make it (``benchmarks/taylor_green.py``). Clamping the pressure at
zero removes the suction the vortex needs instead. Adami et al. move the particles with a
*transport velocity* ``v~`` that differs from the momentum velocity ``v`` by the push of a
constant background pressure ``p_b``, which keeps the arrangement uniform without entering
the momentum (a constant pressure exerts no net force on a fluid element):

    v~_i = v_i + dt a_b,i,    a_b,i = -(p_b / m_i) sum_j (V_i^2 + V_j^2) grad_i W_ij  (Eq. 13)
    x_i += dt v~_i                                                               (Eq. 14)

and they add the momentum that the difference carries, with ``A = rho v (v~ - v)``:

    m_i dv_i/dt += sum_j (V_i^2 + V_j^2) (A_i + A_j)/2 . grad_i W_ij             (Eq. 10)

How it sits in sphsolid's step. The density is the paper's number density Eq. (5), as
Adami's (their Eq. 7). The integrator moves every particle by ``dt v``; the
``transport_velocity`` pass then moves each fluid particle by ``dt^2 a_b`` (so the total
is ``dt v~``), computed on the step's neighbour lists at the moved positions (they moved
by ``v dt``, far less than H: Adami's ``a_b`` is of the positions before the move), and
keeps ``v~ - v = dt a_b`` in the state (``shift_v``) for the next step's
``transport_velocity_force`` pass, the A term. The pressure force stays Eq. (6) and the
viscosity Eq. (7): Adami's density-weighted pair pressure and harmonic-mean viscosity are
the same for a single fluid. Walls enter ``a_b`` with their Akinci volumes (Adami treat
wall particles alike); a solid's particles carry its rest configuration and keep
``v~ = v``.

``p_b`` defaults to ``rho0 c^2`` of the densest fluid, Adami et al.'s choice for the
Taylor-Green vortex (``p_b = p_0``). At a free surface the particles have neighbours on
one side only, and ``a_b`` pushes them out of the fluid: the formulation is for confined
flows (a periodic box, a filled container).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import PAIR_FASTMATH, grad_factor, minimum_image
from .effect import Effect, Pass


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def background_acceleration(kid, H, pb, nb, x, mass, volume, kind, start, index, out, box):
    """``out[i] = -(p_b / m_i) sum_j (V_i^2 + V_j^2) grad_i W_ij`` for every moving fluid
    particle (Eq. 13), 0 for a solid's; walls count with their volumes."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        vi2 = volume[i] * volume[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex, ey, ez = minimum_image(xi - x[j, 0], yi - x[j, 1], zi - x[j, 2], box)
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            s = (vi2 + volume[j] * volume[j]) * g
            ax += s * ex
            ay += s * ey
            az += s * ez
        f = -pb / mass[i] if kind[i] == 0 else 0.0
        out[i, 0] = f * ax
        out[i, 1] = f * ay
        out[i, 2] = f * az


@njit(cache=True, parallel=True)
def transport_shift(dt, nb, x, accel, shift_v):
    """``shift_v = dt a_b`` (= v~ - v) and ``x += dt shift_v`` for every moving particle."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        for a in range(3):
            s = dt * accel[i, a]
            shift_v[i, a] = s
            x[i, a] += dt * s


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def momentum_flux_force(kid, H, nb, x, v, shift_v, density, volume, start, index, force, box):
    """``F_i += sum_j (V_i^2 + V_j^2) (A_i + A_j)/2 . grad_i W_ij`` with
    ``A = rho v (v~ - v)`` (Eq. 10's extra term); a wall is at rest (A = 0)."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        vi2 = volume[i] * volume[i]
        ri = 0.5 * density[i]
        ui0 = ri * v[i, 0]
        ui1 = ri * v[i, 1]
        ui2 = ri * v[i, 2]
        si0 = shift_v[i, 0]
        si1 = shift_v[i, 1]
        si2 = shift_v[i, 2]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex, ey, ez = minimum_image(xi - x[j, 0], yi - x[j, 1], zi - x[j, 2], box)
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            wall = j < nb
            rj = 0.0 if wall else 0.5 * density[j]
            # (A . grad W) = rho v ((v~ - v) . grad W), grad W = g x_ij
            di = g * (si0 * ex + si1 * ey + si2 * ez)
            dj = g * (shift_v[j, 0] * ex + shift_v[j, 1] * ey + shift_v[j, 2] * ez)
            w = vi2 + volume[j] * volume[j]
            fx += w * (ui0 * di + rj * v[j, 0] * dj)
            fy += w * (ui1 * di + rj * v[j, 1] * dj)
            fz += w * (ui2 * di + rj * v[j, 2] * dj)
        force[i, 0] += fx
        force[i, 1] += fy
        force[i, 2] += fz


class TransportVelocityForce(Pass):
    """The momentum that the transport velocity carries (Eq. 10's A term)."""

    name = "transport_velocity_force"

    def run(self, ctx):
        s = ctx.state
        momentum_flux_force(ctx.kernels.gradient, ctx.H, s.n_boundary, s.x, s.v, s.shift_v,
                            s.density, s.volume, ctx.start, ctx.index, s.force, ctx.box)


class TransportVelocity(Pass):
    """Moves each fluid particle on by ``dt^2 a_b`` after the integration (Eqs. 13-14)."""

    name = "transport_velocity"

    def __init__(self, background_pressure: float):
        self.pb = float(background_pressure)
        self.accel = np.zeros((0, 3))

    def run(self, ctx):
        s = ctx.state
        if self.accel.shape[0] != s.n:
            self.accel = np.zeros((s.n, 3))
        background_acceleration(ctx.kernels.gradient, ctx.H, self.pb, s.n_boundary, s.x,
                                s.mass, s.volume, s.kind, ctx.start, ctx.index, self.accel,
                                ctx.box)
        transport_shift(ctx.dt, s.n_boundary, s.x, self.accel, s.shift_v)


def background_pressure(scene, asm) -> float:
    """The scene's ``p_b`` [Pa]: the key's, or ``rho0 c^2`` of its densest fluid."""
    tv = scene.physics.transport_velocity
    if tv.background_pressure is not None:
        return float(tv.background_pressure)
    rho = max((m.density for m in scene.materials if m.kind == "fluid"), default=0.0)
    return rho * asm.c * asm.c


def build(scene, asm, earlier):
    return [TransportVelocityForce(), TransportVelocity(background_pressure(scene, asm))]


EFFECT = Effect(
    "transport_velocity",
    passes={"transport_velocity_force": "forces", "transport_velocity": "after_integrate"},
    table="physics.transport_velocity", build=build, requires=("density",),
    reads=("x", "v", "shift_v", "density", "volume", "mass", "kind"),
    writes=("x", "shift_v", "force"), context_reads=("start", "index", "dt"),
    doc="Adami et al. 2013 transport velocity: particles kept ordered by a background "
        "pressure that does not enter the momentum")
