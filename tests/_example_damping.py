"""A minimal effect, the example of ``docs/effects.md``: velocity damping with time
constant ``TAU`` after each integration, ``v <- v exp(-dt / TAU)`` on every moving
particle. It reads the step's ``dt`` from the step context and has no scene table (it is
on whenever a registry lists it)."""
from __future__ import annotations

import math

from sphsolid.physics.effect import Effect, Pass

TAU = 0.05  # s


class Damping(Pass):
    name = "damping"

    def __init__(self, tau: float):
        self.tau = float(tau)

    def run(self, ctx):
        s = ctx.state
        s.v[s.n_boundary:] *= math.exp(-ctx.dt / self.tau)


EFFECT = Effect(
    "damping", passes={"damping": "after_integrate"},
    build=lambda scene, asm, earlier: [Damping(TAU)],
    reads=("v",), writes=("v",), context_reads=("dt",),
    doc="velocity damping, v <- v exp(-dt / tau)")
