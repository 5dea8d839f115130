"""Nozzle emitters (the water stream of the paper's Fig. 1): which particles are due.

:class:`Emitter` holds the geometry and the schedule, so an emitter's state is explicit
(particles emitted so far); the :class:`Emit` pass appends the particles due at the start
of each step. docs/physics.md (Emitters) states the model.

The nozzle is a disc of radius R on a square lattice of spacing d (the N sites within R of
the centre), across the jet direction. Two patterns (``[[emitters]] pattern``):

* ``layers``: the whole disc leaves at once, one layer every d / v seconds at the jet
  speed v. Its mass flux is N m v / d, which differs from rho pi R^2 v by the lattice's
  count of sites (N = 29 against pi R^2 / d^2 = 28.3 at R = 3 d). Gravity then stretches
  the falling jet: the layers drift apart along it (2.2 d apart after a 0.2 m fall from
  1 m/s) while each stays a flat disc of radius R, with no force to close the gaps, and
  the water's surface shows a band at every layer.
* ``staggered`` (default): each site leaves at its own time, offset within the period by a
  low-discrepancy sequence over the sites, so no two neighbours leave together and there
  are no layers to drift apart. The period is ``T = N m / (rho0 pi R^2 v)``, so the mass
  flux is ``rho0 pi R^2 v`` exactly. The particles that have left are appended in one
  batch per period, each where it would be had it been appended on time (at most one
  period's travel, v T ~ d, past the exit, inside the buffer below), so that the particle
  count changes no more often than with whole layers. Each particle leaves with the velocity field of an
  incompressible jet that gravity accelerates: along the jet ``v``, and towards the axis
  ``-(g_s / 2 v) r`` at distance ``r`` from it, where ``g_s = g . direction``. That is
  continuity, ``div u = 0`` with ``dw/ds = g_s / v`` at the exit (the mass balance of a
  slender jet, ``w R^2 = const``, as in Eggers & Villermaux 2008): the jet thins as
  ``R sqrt(v / w)`` while its speed grows to ``w``, instead of stretching into separate
  discs. The pressure then keeps it on that radius: the ballistic inflow alone would
  close it too fast, and the fluid it squeezes pushes back.

  The first support radius H of the jet is an inflow buffer (as the open boundaries of
  DualSPHysics, Tafuni et al. 2018, and SPHinXsys have): a particle there moves with the
  steady jet's velocity ``w(s) e - (g_s / 2 w(s)) r_perp``, ``w(s) = sqrt(v^2 + 2 g_s
  s)`` at the distance s past the exit (divergence-free, and the exit velocity at s = 0),
  reset at the start of every step. The fluid past the buffer then has its full kernel
  support upstream; without it the jet's upstream end is a free surface, and any
  pressure of the jet below it (the inflow squeezes the jet slightly before the pressure
  sets its radius) pushes it back out of the nozzle.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .physics.body_force import ramped
from .physics.effect import Effect, Pass
from .state import Kind

#: the R2 sequence's constants (1 / p and 1 / p^2, p the plastic number): site (a, b)
#: leaves at the fraction frac(a A1 + b A2) of the period. Neighbours along a row, a
#: column and both diagonals leave at least 0.185 periods apart.
A1 = 0.7548776662466927
A2 = 0.5698402909980532


@njit(cache=True)
def _hold_buffer(nb, body, x, v, b, centre, direction, length, reach, speed, g_s):
    """Velocities of emitter ``b``'s particles in its buffer (axial distance s in [0,
    length) past the exit plane, within ``reach`` of the axis): the steady jet's
    ``w(s) direction - (g_s / 2 w(s)) r_perp`` with ``w(s) = sqrt(speed^2 + 2 g_s s)``
    [m/s]."""
    for i in range(nb, body.shape[0]):
        if body[i] != b:
            continue
        r0 = x[i, 0] - centre[0]
        r1 = x[i, 1] - centre[1]
        r2 = x[i, 2] - centre[2]
        a = r0 * direction[0] + r1 * direction[1] + r2 * direction[2]
        if a < 0.0 or a >= length:
            continue
        p0 = r0 - a * direction[0]
        p1 = r1 - a * direction[1]
        p2 = r2 - a * direction[2]
        if p0 * p0 + p1 * p1 + p2 * p2 > reach * reach:
            continue
        w = math.sqrt(max(speed * speed + 2.0 * g_s * a, 0.25 * speed * speed))
        k = 0.5 * g_s / w
        v[i, 0] = w * direction[0] - k * p0
        v[i, 1] = w * direction[1] - k * p1
        v[i, 2] = w * direction[2] - k * p2


class Emitter:
    """Emission state of one nozzle (module docstring): the disc's sites, the time each
    leaves within the period, and the count emitted so far."""

    def __init__(self, spec, body_id: int, material, d: float, delta0: float,
                 gravity=(0.0, 0.0, 0.0), gravity_ramp: float = 0.0, support: float = 0.0):
        self.spec = spec
        self.body_id = body_id
        self.phase, mat = material
        self.mass = mat.density / delta0
        self.rest_density = mat.density
        self.viscosity = mat.density * mat.kinematic_viscosity
        direction = np.asarray(spec.direction, float)
        direction = direction / np.abs(direction).max()  # no overflow for huge components
        self.direction = direction / np.linalg.norm(direction)
        helper = np.eye(3)[np.argmin(np.abs(self.direction))]
        e1 = np.cross(self.direction, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(self.direction, e1)
        m = int(np.floor(spec.radius / d))
        ab = np.array([(a, b) for a in range(-m, m + 1) for b in range(-m, m + 1)
                       if (a * a + b * b) * d * d <= spec.radius ** 2 * (1 + 1e-12)], float)
        self.offset_r = d * (ab[:, :1] * e1 + ab[:, 1:] * e2)  # m, from the axis
        self.disc = np.asarray(spec.center) + self.offset_r
        n = len(self.disc)
        self.staggered = getattr(spec, "pattern", "staggered") == "staggered"
        if self.staggered:
            # exact mass flux: n particles of mass m per period carry rho0 pi R^2 v
            self.period = n * self.mass / (mat.density * math.pi * spec.radius ** 2
                                           * spec.speed)
            frac = np.mod(ab[:, 0] * A1 + ab[:, 1] * A2, 1.0)
        else:
            self.period = d / spec.speed
            frac = np.zeros(n)
        self.order = np.argsort(frac, kind="stable")  # sites in the order they leave
        self.fraction = frac[self.order]               # of the period, ascending
        # whole layers only with the layered pattern
        self.budget = spec.max_particles if self.staggered else \
            (spec.max_particles // n) * n
        self.g0 = np.asarray(gravity, float)
        self.gravity_ramp = float(gravity_ramp)
        # the buffer past the exit (module docstring), staggered pattern only
        self.buffer = float(support) if self.staggered else 0.0
        self.centre = np.asarray(spec.center, float)
        self.emitted = 0

    @property
    def emitted_layers(self) -> int:
        return self.emitted // len(self.disc)

    def slot_times(self, slots: np.ndarray) -> np.ndarray:
        """Emission times [s] of the slots (the k-th particle this emitter emits)."""
        n = len(self.disc)
        return self.spec.start + (slots // n + self.fraction[slots % n]) * self.period

    def next_time(self) -> float:
        """When the next particle is appended [s] (see :meth:`due`)."""
        te = self.slot_times(np.array([self.emitted]))
        return float(self._batch_times(te)[0])

    def _batch_times(self, te: np.ndarray) -> np.ndarray:
        """The period boundaries at or after the exit times ``te``: particles are appended
        in one batch per period, each where it would be had it left on time. The particle
        count then changes once per period, as with whole layers, so the neighbour lists'
        skin keeps its reuse between batches."""
        start, T = self.spec.start, self.period
        return start + np.ceil((te - start) / T - 1e-9) * T

    def due(self, t: float) -> np.ndarray:
        """The slots appended by time t: exited by t, in a batch due by t (see
        :meth:`_batch_times`), before the jet closes and within the budget."""
        spec = self.spec
        if t + 1e-12 < spec.start or self.emitted >= self.budget:
            return np.zeros(0, np.int64)
        n = len(self.disc)
        layers = math.floor((t + 1e-12 - spec.start) / self.period) + 1
        hi = min(self.budget, layers * n)
        slots = np.arange(self.emitted, max(hi, self.emitted), dtype=np.int64)
        te = self.slot_times(slots)
        return slots[(self._batch_times(te) <= t + 1e-12) & (te < spec.stop)]

    def along_gravity(self, t: float) -> float:
        """g_s = g(t) . direction [m/s^2]."""
        return float(ramped(self.g0, self.gravity_ramp, t) @ self.direction)

    def inflow_rate(self, t: float) -> float:
        """k [1/s] of the exit velocity's part towards the axis, ``-k r_perp``."""
        if not self.staggered:
            return 0.0
        return 0.5 * self.along_gravity(t) / self.spec.speed

    def hold_buffer(self, state, t: float) -> None:
        """Reset the velocities of the particles in the buffer to the steady jet's."""
        if self.buffer <= 0.0:
            return
        reach = self.spec.radius + 0.5 * self.buffer
        n = state.n
        _hold_buffer(state.n_boundary, state.body[:n], state.x[:n], state.v[:n],
                     self.body_id, self.centre, self.direction, self.buffer, reach,
                     float(self.spec.speed), self.along_gravity(t))

    def velocities(self, sites: np.ndarray, t: float) -> np.ndarray:
        """Exit velocities [m/s] of the sites at time t (module docstring)."""
        u = np.tile(self.direction * self.spec.speed, (len(sites), 1))
        return u - self.inflow_rate(t) * self.offset_r[sites]

    def expected(self, t: np.ndarray) -> np.ndarray:
        """Particles emitted by the times ``t`` (the budget as the cap), for estimates."""
        spec, n = self.spec, len(self.disc)
        span = np.minimum(t, spec.stop) - spec.start
        if self.staggered:
            count = n * np.maximum(span, 0.0) / self.period
        else:
            count = n * (np.floor(span / self.period) + 1.0)
        return np.where(t >= spec.start, np.minimum(self.budget, np.maximum(count, 0.0)), 0.0)


class Emit(Pass):
    """Nozzles: append the particles due by now (paper Fig. 1's water stream)."""

    name = "emit"

    def __init__(self, emitters):
        self.emitters = list(emitters)

    def run(self, ctx):
        s = ctx.state
        for e in self.emitters:
            e.hold_buffer(s, ctx.t)
            slots = e.due(ctx.t)
            m = len(slots)
            if not m:
                continue
            te = e.slot_times(slots)
            sites = e.order[slots % len(e.disc)]
            u = e.velocities(sites, ctx.t)
            s.append(kind=np.full(m, Kind.FLUID, np.int8), body=np.full(m, e.body_id),
                     id=s.next_ids(m), phase=np.full(m, e.phase),
                     x=e.disc[sites] + u * (ctx.t - te)[:, None], v=u,
                     mass=np.full(m, e.mass), rest_density=np.full(m, e.rest_density),
                     density=np.full(m, e.rest_density),
                     volume=np.full(m, e.mass / e.rest_density),
                     viscosity=np.full(m, e.viscosity))
            e.emitted += m


EFFECT = Effect(
    "emitters", passes={"emit": "emit"}, table="emitters",
    build=lambda scene, asm, earlier: [Emit(asm.emitters)],
    reads=("body", "x"),
    writes=("kind", "body", "id", "phase", "x", "v", "mass", "rest_density", "density",
            "volume", "viscosity"),
    context_reads=("t",), doc="nozzles that append fluid particles and hold those in "
                              "their buffer (scene [[emitters]])")
