"""Nozzle emitters (the water stream of the paper's Fig. 1): which disc layers are due.

:class:`Emitter` holds the geometry and the schedule, so an emitter's state is explicit
(layers emitted, particles emitted); the :class:`Emit` pass appends the particles due at
the start of each step.
"""
from __future__ import annotations

import numpy as np

from .physics.effect import Effect, Pass
from .state import Kind


class Emitter:
    """Emission state of one nozzle: a square lattice disc of spacing d, one layer every
    d / speed seconds, each layer placed where it would be had it left on time."""

    def __init__(self, spec, body_id: int, material, d: float, delta0: float):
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
        self.disc = np.asarray(spec.center) + d * (ab[:, :1] * e1 + ab[:, 1:] * e2)
        self.period = d / spec.speed
        self.emitted_layers = 0
        self.emitted = 0

    def next_time(self) -> float:
        return self.spec.start + self.emitted_layers * self.period

    def layers_due(self, t: float):
        """Emission times of the layers due by time t that fit the budget."""
        out = []
        while True:
            te = self.next_time() + len(out) * self.period
            if te > t + 1e-12 or te >= self.spec.stop:
                break
            if self.emitted + (len(out) + 1) * len(self.disc) > self.spec.max_particles:
                break
            out.append(te)
        return out


class Emit(Pass):
    """Nozzles: append the disc layers due by now (paper Fig. 1's water stream)."""

    name = "emit"

    def __init__(self, emitters):
        self.emitters = list(emitters)

    def run(self, ctx):
        s = ctx.state
        for e in self.emitters:
            for te in e.layers_due(ctx.t):
                age = ctx.t - te
                m = len(e.disc)
                v = e.direction * e.spec.speed
                s.append(kind=np.full(m, Kind.FLUID, np.int8), body=np.full(m, e.body_id),
                         id=s.next_ids(m), phase=np.full(m, e.phase), x=e.disc + v * age,
                         v=np.tile(v, (m, 1)), mass=np.full(m, e.mass),
                         rest_density=np.full(m, e.rest_density),
                         density=np.full(m, e.rest_density),
                         volume=np.full(m, e.mass / e.rest_density),
                         viscosity=np.full(m, e.viscosity))
                e.emitted_layers += 1
                e.emitted += m


EFFECT = Effect(
    "emitters", passes={"emit": "emit"}, table="emitters",
    build=lambda scene, asm, earlier: [Emit(asm.emitters)],
    writes=("kind", "body", "id", "phase", "x", "v", "mass", "rest_density", "density",
            "volume", "viscosity"),
    context_reads=("t",), doc="nozzles that append fluid layers (scene [[emitters]])")
