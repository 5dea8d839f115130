"""Surface tension, the classic colour-field CSF model: the paper's Eq. (8), after Müller,
Charypar & Gross 2003, "Particle-based fluid simulation for interactive applications",
SCA 2003, §4.4 (docs/physics.md (Surface tension)).

    c_i      = sum_j V_j W_poly6(x_ij)                (colour of i's own phase)
    n_i      = grad c_i  = sum_j V_j grad W_poly6(x_ij)    (points into the fluid)
    lap c_i  = sum_j V_j lap W_poly6(x_ij)
    F_i      = -sigma_i lap c_i n_i / |n_i| * V_i     where |n_i| h > normal_threshold

(the paper writes F = alpha kappa n with kappa = -lap C / |n|, a force density; times V_i
it is a force). Müller's colour kernel is always poly6 with the scene's support radius,
whatever kernel set the rest of the step uses, as in the original. The sums run over
i's own phase and the walls (a wall is neutral, as in the paper's model) and include i
itself. The model is single-phase: each material feels its own ``surface_tension``
against everything else; pair coefficients need the paper's model.

Its known weakness, which the paper sets out to fix, is that lap c from a truncated
kernel is noisy and biased at the surface (``tests/unit/test_surface_tension.py`` states the
curvature error beside the paper model's).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import POLY6, grad_factor, laplacian, w
from .effect import Buffers, Effect, Pass
from .surface_tension_paper import capillary_limit


@njit(cache=True, parallel=True)
def mueller_force(H, h, threshold, nb, x, volume, phase, sigma_air, start, index, colour,
                  kappa, force):
    """Adds the CSF force; writes the colour c_i and the curvature -lap c/|n| [1/m]."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        pi = phase[i]
        c = 0.0
        nx = 0.0
        ny = 0.0
        nz = 0.0
        lap = 0.0
        for kk in range(start[q], start[q + 1]):
            j = index[kk]
            if j >= nb and phase[j] != pi:
                continue
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            r = math.sqrt(ex * ex + ey * ey + ez * ez)
            vj = volume[j]
            c += vj * w(POLY6, r, H)
            g = vj * grad_factor(POLY6, r, H)
            nx += g * ex
            ny += g * ey
            nz += g * ez
            lap += vj * laplacian(POLY6, POLY6, r, H)
        colour[i] = c
        mag = math.sqrt(nx * nx + ny * ny + nz * nz)
        if mag * h > threshold:
            kappa[i] = -lap / mag
            s = -sigma_air[pi] * lap / mag * volume[i]
            force[i, 0] += s * nx
            force[i, 1] += s * ny
            force[i, 2] += s * nz
        else:
            kappa[i] = 0.0


class SurfaceTensionMueller(Pass):
    """Paper Eq. (8), Müller 2003's colour-field CSF."""

    name = "surface_tension"

    def __init__(self, sigma_air, threshold: float, capillary_dt: float):
        self.sigma_air = np.asarray(sigma_air, dtype=np.float64)
        self.threshold = float(threshold)
        self.capillary_dt = float(capillary_dt)
        self.buf = Buffers(colour=(), kappa=())

    def run(self, ctx):
        s = ctx.state
        b = self.buf.views(s)
        mueller_force(ctx.H, ctx.h, self.threshold, s.n_boundary, s.x, s.volume, s.phase,
                      self.sigma_air, ctx.start, ctx.index, b.colour, b.kappa, s.force)

    def dt_limits(self, ctx, v_max, a_max):
        return (("capillary", self.capillary_dt),)

    def frame_fields(self, ctx):
        s = ctx.state
        b = self.buf.views(s)
        m = s.moving
        return {"colour": b.colour[m].astype(np.float32),
                "curvature": b.kappa[m].astype(np.float32)}


def build(scene, asm, earlier):
    sigma_air, _, dt_cap = capillary_limit(scene, asm)
    return [SurfaceTensionMueller(sigma_air, scene.physics.surface_tension.normal_threshold,
                                  dt_cap)]


EFFECT = Effect(
    "surface_tension_mueller2003", passes={"surface_tension": "forces"},
    table="physics.surface_tension",
    when=lambda scene, asm: scene.physics.surface_tension.model == "mueller2003",
    build=build, requires=("density",), reads=("x", "volume", "phase"), writes=("force",),
    context_reads=("start", "index"), doc="Müller 2003 colour-field surface tension, Eq. (8)")
