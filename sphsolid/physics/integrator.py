"""Symplectic (semi-implicit) Euler, docs/physics.md (Time step): ``v += dt F/m``, then
``x += dt v``, fused with the wall safety net of ``boundary_akinci2012`` and the
per-particle health check.

Health codes written per particle: 0 fine, 1 non-finite position or velocity, 2 beyond
the outermost wall sheet (tunnelled out of the container), 3 a fluid particle that crossed
a face of the container that is not a wall (the sides and top of a ``floor`` container,
every face of a ``none`` one): it has left the domain, and the simulation removes it at
the end of the step and counts it as outflow (``Simulation.remove_outflow``). A solid
particle there is clamped instead (removing part of a solid would break it).

The step's time step comes first (:class:`TimeStep`): the smallest of every earlier
pass's limits, the rule's cap and the time left to the next frame.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .effect import Effect, Pass, Unstable


@njit(cache=True, parallel=True)
def integrate(dt, nb, x, v, force, mass, kind, box_lo, box_hi, walled, escape, health,
              clamped, box=None):
    """``box``: the domain's periods (``kernels.period_box``): on an axis that wraps, a
    particle that crosses a face comes back in through the opposite one, a whole period
    away (that axis has no walls and no open faces). ``walled[a, s]`` (s = 0 lower, 1 upper) says whether axis a's face is a wall
    (particles beyond are clamped) or only the domain bound: a fluid particle beyond it
    has left (code 3, not clamped), a solid one is clamped (never counted as escape).
    ``escape`` is the wall thickness beyond which a particle has left through a wall.
    ``clamped``: 0 not clamped, 1 clamped at walls only, 2 clamped at a face that is not
    a wall (a solid particle)."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        inv_m = 1.0 / mass[i]
        code = 0
        hit = 0
        for a in range(3):
            v[i, a] += dt * force[i, a] * inv_m
            x[i, a] += dt * v[i, a]
            if box is not None:  # pruned by Numba where nothing wraps (box None)
                if box[a] > 0.0:
                    x[i, a] -= box[a] * np.floor((x[i, a] - box_lo[a]) * box[3 + a])
            if not (math.isfinite(x[i, a]) and math.isfinite(v[i, a])):
                code = 1
        if code == 0 and kind[i] == 0:  # fluid: out through a face that is not a wall
            for a in range(3):
                if ((x[i, a] < box_lo[a] and not walled[a, 0])
                        or (x[i, a] > box_hi[a] and not walled[a, 1])):
                    code = 3
        if code == 0:
            for a in range(3):
                if x[i, a] < box_lo[a]:
                    if walled[a, 0] and x[i, a] < box_lo[a] - escape:
                        code = 2
                    x[i, a] = box_lo[a]
                    if v[i, a] < 0.0:
                        v[i, a] = 0.0
                    hit = max(hit, 1 if walled[a, 0] else 2)
                elif x[i, a] > box_hi[a]:
                    if walled[a, 1] and x[i, a] > box_hi[a] + escape:
                        code = 2
                    x[i, a] = box_hi[a]
                    if v[i, a] > 0.0:
                        v[i, a] = 0.0
                    hit = max(hit, 1 if walled[a, 1] else 2)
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


class TimeStep(Pass):
    """dt = min over every pass's limit, the rule's cap and the time left to the next frame."""

    name = "time_step"

    def __init__(self, passes):
        self.passes = tuple(passes)
        self.v2 = self.a2 = np.empty(0)

    def run(self, ctx):
        s = ctx.state
        rule = ctx.rule
        m = s.n - s.n_boundary
        if self.v2.shape[0] != m:
            self.v2 = np.empty(m)
            self.a2 = np.empty(m)
        speeds(s.n_boundary, s.v, s.force, s.mass, self.v2, self.a2)
        v_max = math.sqrt(float(self.v2.max())) if m else 0.0
        a_max = math.sqrt(float(self.a2.max())) if m else 0.0
        if not (math.isfinite(v_max) and math.isfinite(a_max)):
            bad = np.nonzero(~np.isfinite(self.v2) | ~np.isfinite(self.a2))[0]
            raise Unstable("velocity or acceleration is not finite", "acceleration", bad)
        dt, which = rule.max, "max"
        for p in self.passes:
            for name, value in p.dt_limits(ctx, v_max, a_max):
                if value < dt:
                    dt, which = value, name
        if dt < rule.min:
            fast = np.argsort(-self.a2)[:10]
            raise Unstable(f"time step {dt:.3e} s ({which} limit) fell below "
                           f"simulation.time_step.min = {rule.min:.3e} s "
                           f"(max speed {v_max:.3g} m/s, max acceleration {a_max:.3g} m/s^2)",
                           "time_step", fast)
        left = ctx.t_next_frame - ctx.t
        if dt >= left:
            dt, which = left, "frame"
        elif dt > 0.5 * left:
            # two even steps instead of one full step and a sliver; counted under its own
            # name so that run.json's limited_by says why the step was shorter than its limit
            dt, which = 0.5 * left, "frame_split"
        ctx.dt = dt
        ctx.dt_limit = which
        ctx.v_max = v_max


class Integrate(Pass):
    """Symplectic Euler with the wall safety net; stops the run on a broken particle and
    hands the fluid particles that left through an open face on in ``ctx.leaving``
    (storage slots), which the simulation removes at the end of the step."""

    name = "integrate"

    def __init__(self, box_lo, box_hi, walled, escape: float):
        self.box_lo = box_lo
        self.box_hi = box_hi
        self.walled = walled
        self.escape = float(escape)
        self.health = np.zeros(0, dtype=np.int8)
        # per moving particle, this step: 1 at a wall, 2 at a face that is not a wall
        self.clamped = np.zeros(0, dtype=np.int8)
        self.none = np.zeros(0, dtype=np.int64)

    def run(self, ctx):
        s = ctx.state
        m = s.n - s.n_boundary
        if self.health.shape[0] != m:
            self.health = np.zeros(m, dtype=np.int8)
            self.clamped = np.zeros(m, dtype=np.int8)
        integrate(ctx.dt, s.n_boundary, s.x, s.v, s.force, s.mass, s.kind, self.box_lo,
                  self.box_hi, self.walled, self.escape, self.health, self.clamped, ctx.box)
        ctx.leaving = self.none
        if self.health.any():
            bad = np.nonzero(self.health)[0]
            codes = self.health[bad]
            if np.any(codes == 1):
                ids = bad[codes == 1]
                raise Unstable("position or velocity is not finite", "velocity", ids)
            if np.any(codes == 2):
                raise Unstable("particles went through a wall and left the container",
                               "position", bad[codes == 2])
            ctx.leaving = s.n_boundary + bad  # all code 3: out through an open face
        hits = np.bincount(self.clamped, minlength=3)
        ctx.clamp_count += int(hits[1] + hits[2])
        ctx.open_clamp_count += int(hits[2])


EFFECT = Effect(
    "integrator", passes={"time_step": "time_step", "integrate": "integrate"},
    build=lambda scene, asm, earlier: [
        TimeStep(earlier),
        Integrate(asm.box_lo, asm.box_hi, asm.walled, scene.container.layers * asm.d)],
    reads=("v", "force", "mass", "kind"), writes=("x", "v"),
    context_reads=("t", "t_next_frame"), context_writes=("dt", "dt_limit", "v_max",
                                                         "clamp_count", "open_clamp_count",
                                                         "leaving"),
    doc="the time step and symplectic Euler (always on)")
