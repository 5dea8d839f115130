"""Particle shifting, after Lind, Xu, Stansby & Rogers 2012, "Incompressible smoothed
particle hydrodynamics for free-surface flows: a generalised diffusion-based algorithm
for stability and validations for impulsive flows and propagating waves", JCP 231:1499
(§3, the Fickian shifting law and its free-surface form), itself after Xu, Stansby &
Laurence 2009 (JCP 228:6703). Not part of the paper sphsolid follows: a deviation,
enabled only by a ``[physics.particle_shifting]`` table.

Why sphsolid has it, and what it does not do. The paper's surface-tension force
(``surface_tension_paper``) is a function of the particle *arrangement* as well as of the
shape: each outer-layer particle carries ``V_i |grad C_i|`` of the interface whatever the
area around it, so the pull per unit area follows the number of outer particles per unit
area. The l = 2 check of ``tests/physics/test_validation_surface_tension.py`` splits the l = 2
displacement of a relaxed drop (R/d = 10) into its radial and tangential parts: the
radial part alone (the shape changes, the same particles stay on the surface, spread)
gives +0.23 to +0.75 of Rayleigh's restoring force, with the wrong sign; the tangential
part alone (still a sphere, the outer layer bunched at the poles) gives -0.75 to -1.33
of it. The packing follows the flow and lags the shape, so the force feeds the mode
(issue 4). Shifting is meant to keep the arrangement uniform so that the force follows
the shape. Measured at R/d = 10 with coefficient 0.2, from a lattice sphere given the
l = 2 potential flow: the drop oscillates but with a period 13-14% short of Rayleigh's, and whether the
amplitude decays (-0.7 1/s) or grows (+1.5 1/s) depends on the axis of the same start
(the run is chaotic); the static drop's parasitic speeds rise from 2e-3 to 5e-2 m/s and
its Young-Laplace jump from +1.7% to +23%. It does not make the force per unit area
independent of the packing, which is what the mode needs. No shipped scene uses it. These
figures are of the colour-gradient force without the interface area each particle
stands for; ``surface_tension_paper`` gives it that area (step 4 of its docstring), which
holds the mode without shifting.

The law (Lind et al. 2012, Fick's law with the particle concentration C):

    grad C_i  = sum_j V_j grad_i W_ij                  (all neighbours, walls included)
    dr_i      = -D grad C_i,   D = coefficient * h^2   (h = H/2; per step, as Lind's D)

which moves a particle away from crowded neighbours. At a free surface grad C is large
and normal to it, and its normal part would spread the fluid; Lind et al. therefore keep
only the tangential part of dr near the surface,

    dr_i <- (I - n_i n_i) dr_i     for particles near the surface,

with the normal coefficient (their alpha) 0. Deviations, each for a stated reason:

* the normal n_i is the direction of the Shepard-smoothed gradient
  ``sum_j V_j W_ij grad C_j`` (moving neighbours, i included), not of grad C_i itself:
  with i's own gradient the tangential part would vanish identically, and the smoothed
  one is the local mean surface orientation, against which i's own gradient has a
  tangential part where the outer layer is unevenly packed
  (``tests/unit/test_particle_shifting.py``: a jittered surface layer is spread along it);
* "near the surface" is ``|grad C_j| h > surface_threshold`` for i or any moving
  neighbour j (Lind et al. use a divergence-of-position test); the neighbour rule also
  catches the second layer, whose gradient has a normal part that would push it into
  the first;
* |dr_i| is capped at ``max_shift * h`` (as Xu et al. 2009 cap theirs) so that an
  isolated or splashing particle, whose grad C is large, cannot jump;
* the velocity and the other fields are not re-interpolated to the shifted position
  (Lind et al. correct them by a first-order Taylor expansion); the density is
  recomputed by summation at the start of every step anyway, and the error in the
  velocity is ``dr . grad v``, second order in the small shift;
* only fluid particles shift: a solid's particles carry its rest configuration.

The pass runs after the integration, on the neighbour lists of the step (the positions
have moved by ``v dt`` since, much less than the support radius). Cost: two neighbour
loops, about the cost of the density pass each.
"""
from __future__ import annotations

import math

from numba import njit, prange

from ..kernels import NO_PERIOD, grad_factor, minimum_image, w
from .effect import Buffers, Effect, Pass


@njit(cache=True, parallel=True)
def _concentration_gradient(kid, H, nb, x, volume, start, index, out, box):
    """``out[i] = sum_j V_j grad_i W_ij`` for moving i (it points toward the neighbours)."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for kk in range(start[q], start[q + 1]):
            j = index[kk]
            if j == i:
                continue
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H) * volume[j]
            gx += g * ex
            gy += g * ey
            gz += g * ez
        out[i, 0] = gx
        out[i, 1] = gy
        out[i, 2] = gz


def concentration_gradient(kid, H, nb, x, volume, start, index, out, box=NO_PERIOD):
    """The concentration gradient of every moving particle, into ``out``. ``box``: the
    domain's periods (``kernels.period_box``; default: no axis wraps)."""
    _concentration_gradient(kid, H, nb, x, volume, start, index, out, box)


@njit(cache=True, parallel=True)
def _shift_displacements(vkid, H, h, coefficient, threshold, max_shift, nb, x, volume, kind,
                         grad_c, start, index, dr, box):
    """``dr[i]``: the shift of every moving particle (0 for solids), from ``grad_c``."""
    n = x.shape[0]
    D = coefficient * h * h
    cap = max_shift * h
    for q in prange(n - nb):
        i = nb + q
        if kind[i] != 0:  # only fluid particles shift (module docstring)
            dr[i, 0] = 0.0
            dr[i, 1] = 0.0
            dr[i, 2] = 0.0
            continue
        sx = 0.0
        sy = 0.0
        sz = 0.0
        near = 0
        for kk in range(start[q], start[q + 1]):
            j = index[kk]
            if j < nb:
                continue
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            wv = w(vkid, math.sqrt(ex * ex + ey * ey + ez * ez), H) * volume[j]
            gx = grad_c[j, 0]
            gy = grad_c[j, 1]
            gz = grad_c[j, 2]
            sx += wv * gx
            sy += wv * gy
            sz += wv * gz
            if math.sqrt(gx * gx + gy * gy + gz * gz) * h > threshold:
                near = 1  # i or a neighbour is in the outer layer (module docstring)
        dx = -D * grad_c[i, 0]
        dy = -D * grad_c[i, 1]
        dz = -D * grad_c[i, 2]
        m = math.sqrt(sx * sx + sy * sy + sz * sz)
        if near == 1 and m > 0.0:
            # keep the tangential part only (Lind et al.'s free-surface form, alpha = 0),
            # tangent to the smoothed gradient's direction (module docstring)
            nx = sx / m
            ny = sy / m
            nz = sz / m
            dn = dx * nx + dy * ny + dz * nz
            dx -= dn * nx
            dy -= dn * ny
            dz -= dn * nz
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        if ln > cap:  # Xu et al. 2009's cap on one step's shift
            s = cap / ln
            dx *= s
            dy *= s
            dz *= s
        dr[i, 0] = dx
        dr[i, 1] = dy
        dr[i, 2] = dz


def shift_displacements(vkid, H, h, coefficient, threshold, max_shift, nb, x, volume, kind,
                        grad_c, start, index, dr, box=NO_PERIOD):
    """The shift of every moving particle, into its output. ``box``: the domain's
    periods (``kernels.period_box``; default: no axis wraps)."""
    _shift_displacements(vkid, H, h, coefficient, threshold, max_shift, nb, x, volume, kind,
                         grad_c, start, index, dr, box)


@njit(cache=True, parallel=True)
def apply_shift(nb, x, dr):
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        x[i, 0] += dr[i, 0]
        x[i, 1] += dr[i, 1]
        x[i, 2] += dr[i, 2]


class ParticleShifting(Pass):
    """Lind et al. 2012 particle shifting, after the integration (a deviation from the
    paper: see the module docstring)."""

    name = "particle_shifting"

    def __init__(self, coefficient: float, threshold: float, max_shift: float):
        self.coefficient = float(coefficient)
        self.threshold = float(threshold)
        self.max_shift = float(max_shift)
        self.buf = Buffers(grad_c=(3,), dr=(3,))

    def run(self, ctx):
        s = ctx.state
        b = self.buf.views(s)
        # the neighbour lists of this step: positions moved by v dt since, << H
        concentration_gradient(ctx.kernels.gradient, ctx.H, s.n_boundary, s.x, s.volume,
                               ctx.start, ctx.index, b.grad_c, box=ctx.box)
        shift_displacements(ctx.kernels.value, ctx.H, ctx.h, self.coefficient, self.threshold,
                            self.max_shift, s.n_boundary, s.x, s.volume, s.kind, b.grad_c,
                            ctx.start, ctx.index, b.dr, box=ctx.box)
        apply_shift(s.n_boundary, s.x, b.dr)


def build(scene, asm, earlier):
    ps = scene.physics.particle_shifting
    return [ParticleShifting(ps.coefficient, ps.surface_threshold, ps.max_shift)]


EFFECT = Effect(
    "particle_shifting", passes={"particle_shifting": "after_integrate"},
    table="physics.particle_shifting", build=build, requires=("density",),
    reads=("x", "volume", "kind"), writes=("x",), context_reads=("start", "index"),
    doc="Lind et al. 2012 particle shifting, after the integration")
