"""Body force: the force accumulator of every moving particle reset to its weight m_i g.
Gravity is the only external force of the paper's scenes (its text lists the particle
attributes with f the accumulated force and names no body-force term); :class:`BodyForce`
ramps g(t) up (docs/physics.md (Time step)). It is the first force of every step: it resets the
accumulator that the other forces add to.

A Numba loop, not the NumPy broadcast ``force[nb:] = mass[nb:, None] * g``: the broadcast
runs an outer loop of n steps over an inner one of length 3, several times slower, and
the loop gives the same values bit for bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .effect import Effect, Pass


@njit(cache=True, parallel=True)
def reset_to_weight(nb, mass, g, force):
    """``force[i] = mass[i] * g`` for every moving particle ``i >= nb`` [N]."""
    g0 = g[0]
    g1 = g[1]
    g2 = g[2]
    for q in prange(mass.shape[0] - nb):
        i = nb + q
        m = mass[i]
        force[i, 0] = m * g0
        force[i, 1] = m * g1
        force[i, 2] = m * g2


def ramped(g0: np.ndarray, ramp: float, t: float) -> np.ndarray:
    """g(t): ``g0`` ramped up over ``ramp`` seconds (none when ramp = 0) [m/s^2]."""
    if ramp > 0.0 and t < ramp:
        # PySPH hydrostatic_tank damping ramp (docs/physics.md (Time step))
        return g0 * 0.5 * (math.sin((-0.5 + t / ramp) * math.pi) + 1.0)
    return g0


class BodyForce(Pass):
    """Resets the force accumulator to ``m g(t)``; g(t) ramps up over ``ramp`` seconds."""

    name = "body_force"

    def __init__(self, gravity, ramp: float):
        self.g0 = np.asarray(gravity, dtype=np.float64)
        self.ramp = float(ramp)

    def gravity(self, t: float) -> np.ndarray:
        return ramped(self.g0, self.ramp, t)

    def run(self, ctx):
        s = ctx.state
        reset_to_weight(s.n_boundary, s.mass, self.gravity(ctx.t), s.force)

    def dt_limits(self, ctx, v_max, a_max):
        if a_max > 0.0:
            return (("force", ctx.rule.force_factor * math.sqrt(ctx.h / a_max)),)
        return ()


EFFECT = Effect(
    "body_force", passes={"body_force": "forces"},
    build=lambda scene, asm, earlier: [BodyForce(scene.simulation.gravity,
                                                 scene.simulation.gravity_ramp)],
    reads=("mass",), writes=("force",), context_reads=("t",),
    doc="gravity, ramped; resets the force accumulator (always on)")
