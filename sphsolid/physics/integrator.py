"""Symplectic (semi-implicit) Euler, physics.md §4.4: ``v += dt F/m``, then ``x += dt v``,
fused with the wall safety net of ``boundary_akinci2012`` and the per-particle health check.

Health codes written per particle: 0 fine, 1 non-finite position or velocity, 2 beyond
the outermost wall sheet (tunnelled out of the container).
"""
from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True, parallel=True)
def integrate(dt, nb, x, v, force, mass, box_lo, box_hi, walled, escape, health, clamped):
    """``walled[a, s]`` (s = 0 lower, 1 upper) says whether axis a's face is a wall
    (particles beyond are clamped) or only the domain bound (also clamped, never counted
    as escape). ``escape`` is the wall thickness beyond which a particle has left."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        inv_m = 1.0 / mass[i]
        code = 0
        hit = 0
        for a in range(3):
            v[i, a] += dt * force[i, a] * inv_m
            x[i, a] += dt * v[i, a]
            if not (math.isfinite(x[i, a]) and math.isfinite(v[i, a])):
                code = 1
        if code == 0:
            for a in range(3):
                if x[i, a] < box_lo[a]:
                    if walled[a, 0] and x[i, a] < box_lo[a] - escape:
                        code = 2
                    x[i, a] = box_lo[a]
                    if v[i, a] < 0.0:
                        v[i, a] = 0.0
                    hit = 1
                elif x[i, a] > box_hi[a]:
                    if walled[a, 1] and x[i, a] > box_hi[a] + escape:
                        code = 2
                    x[i, a] = box_hi[a]
                    if v[i, a] > 0.0:
                        v[i, a] = 0.0
                    hit = 1
        health[q] = code
        clamped[q] = hit


@njit(cache=True, parallel=True)
def speeds(nb, v, force, mass, out_v2, out_a2):
    n = v.shape[0]
    for q in prange(n - nb):
        i = nb + q
        out_v2[q] = v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2
        inv_m = 1.0 / mass[i]
        out_a2[q] = (force[i, 0] ** 2 + force[i, 1] ** 2 + force[i, 2] ** 2) * inv_m * inv_m
