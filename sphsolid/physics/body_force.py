"""Body force: the force accumulator of every moving particle reset to its weight m_i g.
Gravity is the only external force of the paper's scenes (its text lists the particle
attributes with f the accumulated force and names no body-force term); the ramp of g(t)
is ``step.BodyForce`` (physics.md §9.1).

A Numba loop, not the NumPy broadcast ``force[nb:] = mass[nb:, None] * g``: that runs an
outer loop of n steps over an inner one of length 3 and measured 118-146 us for duck_stream's
8,000 moving particles (1 thread), against 10-20 us here, the same values bit for bit.
"""
from __future__ import annotations

from numba import njit, prange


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
