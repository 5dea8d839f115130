"""Elastic forces between the particles of one solid body, paper §3.1 Eq. (4).

The paper (after Müller et al. 2004, "Point based animation of elastic, plastic and
melting objects", SCA 2004, and Solenthaler et al. 2007, "A unified particle model for
fluid-solid interactions", CAVW 18(1)) computes, from a rest configuration, the
displacement gradient of each solid particle, a Green strain, a Hookean stress and the
force ``F_ji = -2 V^2 (I + grad u_i^T) sigma_i grad W(x_i - x_j)``.

What we implement (docs/physics.md (Elasticity)):

* Rest configuration per body, fixed for the whole run: the neighbours within H of the
  same body at t = 0, the rest positions X, rest volumes V0 = m / rho0 (= 1/delta0 on
  the lattice), and the kernel-gradient correction of Peer et al. 2018 ("An implicit SPH
  formulation for incompressible linearly elastic solids", CGF 37(6)):
  ``L_i = (sum_j V0_j (X_j - X_i) (x) G_ij)^-1`` with ``G_ij = grad W(X_i - X_j)``.
* Deformation gradient ``F_i = I + grad u_i = sum_j V0_j (x_j - x_i) (x) (L_i^T G_ij)``,
  exact for every affine motion, rigid rotations included, also at the body's surface
  (without L the sum deficiency there turns a rotation into spurious forces).
* Green strain ``E = (F^T F - I)/2`` (rotation-invariant, so no corotation is needed),
  St. Venant-Kirchhoff ``S = lambda tr(E) I + 2 mu E``, first Piola stress ``P = F S``,
  energy ``U = sum_i V0_i (mu E:E + lambda/2 tr(E)^2)``.
* The force is the exact negative gradient of U (the paper's Eq. (4) is "-grad_u U"):
  ``f_i = sum_j V0_i V0_j (P_i L_i^T G_ij + P_j L_j^T G_ij)``.

This settles the paper's factor 2 and transpose (docs/physics.md (Elasticity)): its
``(I + grad u^T)`` is our F (Müller writes gradients as rows), and its factor 2 belongs
to Müller's un-halved strain; with the halved Green strain the energy gradient carries no 2. The
finite-difference energy test and the cantilever period (Euler-Bernoulli) check it.

Elastic forces act only inside a body, over the rest neighbour lists; the coupling to
fluids and other bodies is the pressure and viscosity of the ordinary passes (paper §3.2).

*Deviation (pressure between solid particles):* the pressure, artificial-viscosity and
viscosity passes act on every pair, solid-solid pairs included, as in Solenthaler et al.
2007's unified model (density, pressure and viscosity summed over all neighbours whatever
their material; docs/physics.md (Elasticity)) and the paper's own "special fluid
constrained to solid deformation". The paper's §3.2 also says that F_solid-solid "is
solved using Equation (4)", which read alone would leave solid pairs to the elastic force
only. We keep the
pressure there: a solid particle's P_i is what it pushes its fluid neighbours with, and
it is set by the same number density (Eq. 5) whoever the neighbours are. The cost of the
choice, measured in ``tests/unit/test_elasticity.py`` (virial of a compressed block): with the
default clamp of negative pressure the EOS adds to a solid, *in compression only*, a bulk
stiffness of about ``rho0 c^2`` (0.59 of it on an 11^3 block, whose outer layers are
below rest density; tension: none). On duck_stream that is 7.2e6 Pa against the duck's
elastic K = E / (3 (1 - 2 nu)) = 4.2e5 Pa, on duck_sink 4.7e6 against 8.3e5: the ducks
resist compression mostly through the EOS and stretching and shear through Eq. (4) alone.
The cantilever validation has no pressure pass, so it tests Eq. (4) alone.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, PAIR_FASTMATH, grad_factor, minimum_image
from .effect import Effect, Pass


def lame(youngs_modulus: float, poisson_ratio: float):
    """Lamé parameters (lambda, mu) [Pa]."""
    E, nu = youngs_modulus, poisson_ratio
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def p_wave_speed(youngs_modulus, poisson_ratio, density) -> float:
    """sqrt((lambda + 2 mu) / rho) [m/s], the fastest elastic wave
    (docs/physics.md (Time step))."""
    lam, mu = lame(youngs_modulus, poisson_ratio)
    return math.sqrt((lam + 2 * mu) / density)


@njit(cache=True, parallel=True)
def _rest_gradients(kid, H, X, rest_start, rest_index, G):
    for i in prange(X.shape[0]):
        for k in range(rest_start[i], rest_start[i + 1]):
            j = rest_index[k]
            ex = X[i, 0] - X[j, 0]
            ey = X[i, 1] - X[j, 1]
            ez = X[i, 2] - X[j, 2]
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            G[k, 0] = g * ex
            G[k, 1] = g * ey
            G[k, 2] = g * ez


class RestConfiguration:
    """Rest data of all solid particles, rows in solid order (``rows[s]`` = particle index).

    ``start``/``index`` list the rest neighbours of solid row s as solid rows; ``G`` holds
    grad W(X_i - X_j) per pair, ``L`` the correction per row, ``V0`` the rest volumes.
    """

    def __init__(self, particles, bodies, X, V0, kid: int, H: float, correct: bool = True):
        from ..neighbors import CellList

        self.particles = np.asarray(particles, dtype=np.int64)
        self.X = np.ascontiguousarray(X, dtype=np.float64)
        self.V0 = np.asarray(V0, dtype=np.float64)
        body = np.asarray(bodies)
        n = len(self.particles)
        if n:
            cl = CellList.around(self.X, H)
            start, index = cl.build(self.X, 0)
            keep = body[index] == np.repeat(body, np.diff(start))  # same body only
            # every row holds at least the particle itself, so reduceat sees no empty row
            counts = np.add.reduceat(keep.astype(np.int64), start[:-1])
            self.start = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(counts, out=self.start[1:])
            self.index = index[keep].astype(np.int64)
        else:
            self.start = np.zeros(1, dtype=np.int64)
            self.index = np.zeros(0, dtype=np.int64)
        self.G = np.zeros((len(self.index), 3))
        _rest_gradients(kid, H, self.X, self.start, self.index, self.G)
        self.L = np.tile(np.eye(3), (n, 1, 1))
        #: projector onto the reference directions the neighbourhood spans (I unless the
        #: correction matrix is singular: a sheet or a rod, see stvk_stress)
        self.Q = np.tile(np.eye(3), (n, 1, 1))
        if correct:
            for s in range(n):
                a, b = self.start[s], self.start[s + 1]
                dX = self.X[self.index[a:b]] - self.X[s]
                M = np.einsum("k,ka,kb->ab", self.V0[self.index[a:b]], dX, self.G[a:b])
                # sparse neighbourhoods (a sheet, a rod, a lone particle) make M singular:
                # the pseudo-inverse corrects the directions that exist and leaves the rest
                self.L[s] = np.linalg.pinv(M, rcond=1e-6)
                if np.linalg.matrix_rank(M, tol=1e-6 * np.abs(M).max()) < 3:
                    self.Q[s] = M @ self.L[s]


def deformation_gradient(x, rows, V0, start, index, G, L, F, box=NO_PERIOD):
    """F_s = sum_j V0_j (x_j - x_s) (x) (L_s^T G_sj) for every solid row s, with the
    nearest image of x_j on the axes that wrap (``box``: ``kernels.period_box``; default:
    no axis wraps): a solid carried across a periodic face keeps its shape."""
    _deformation_gradient(x, rows, V0, start, index, G, L, F, box)


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _deformation_gradient(x, rows, V0, start, index, G, L, F, box):
    """:func:`deformation_gradient`.

    The nine sums are scalars, not a 3x3 scratch array per row (an allocation each), so
    the pair loop vectorizes (``kernels.PAIR_FASTMATH``)."""
    for s in prange(rows.shape[0]):
        i = rows[s]
        a00 = 0.0
        a01 = 0.0
        a02 = 0.0
        a10 = 0.0
        a11 = 0.0
        a12 = 0.0
        a20 = 0.0
        a21 = 0.0
        a22 = 0.0
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        for k in range(start[s], start[s + 1]):
            t = np.uint32(index[k])  # unsigned: see kernels.py
            j = np.uint32(rows[t])
            v = V0[t]
            ex, ey, ez = minimum_image(x[j, 0] - xi, x[j, 1] - yi, x[j, 2] - zi, box)
            dx = v * ex
            dy = v * ey
            dz = v * ez
            g0 = G[k, 0]
            g1 = G[k, 1]
            g2 = G[k, 2]
            a00 += dx * g0
            a01 += dx * g1
            a02 += dx * g2
            a10 += dy * g0
            a11 += dy * g1
            a12 += dy * g2
            a20 += dz * g0
            a21 += dz * g1
            a22 += dz * g2
        for b in range(3):
            l0 = L[s, 0, b]
            l1 = L[s, 1, b]
            l2 = L[s, 2, b]
            F[s, 0, b] = a00 * l0 + a01 * l1 + a02 * l2
            F[s, 1, b] = a10 * l0 + a11 * l1 + a12 * l2
            F[s, 2, b] = a20 * l0 + a21 * l1 + a22 * l2


@njit(cache=True, inline="always")
def _sandwich(q, a, out):
    """out = q a q for 3x3 arrays (out may be a)."""
    m = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            t00 = 0.0
            for k in range(3):
                t00 += a[i, k] * q[k, j]
            m[i, j] = t00
    for i in range(3):
        for j in range(3):
            t00 = 0.0
            for k in range(3):
                t00 += q[i, k] * m[k, j]
            out[i, j] = t00


@njit(cache=True, parallel=True)
def stvk_stress(F, Q, lam, mu, P, energy_density):
    """Green strain, St. Venant-Kirchhoff S and first Piola stress P = F S per row.
    ``lam``/``mu`` per row [Pa] (each body has its material).

    ``Q`` projects onto the reference directions a particle's rest neighbours span. It is
    I in any body more than one particle thick. In a one-particle-thick sheet F = M L is
    only the in-plane projector at rest, so the Green strain would read E_nn = -1/2 (a
    sheet at rest full of elastic energy); the strain is taken as Q E Q instead (the
    thickness stretch is not measurable from in-plane neighbours), and Q S Q is then the
    stress conjugate to E, so the force stays the exact energy gradient."""
    for s in prange(F.shape[0]):
        # 3x3 products written out on scratch arrays (numba's ``@`` on 3x3 goes through
        # BLAS at ~0.5 us a row); the projection is skipped where Q = I (no-op there)
        E = np.empty((3, 3))
        T = np.empty((3, 3))
        for a in range(3):
            for b in range(3):
                c = 0.0
                for k in range(3):
                    c += F[s, k, a] * F[s, k, b]
                E[a, b] = 0.5 * (c - (1.0 if a == b else 0.0))
        q = Q[s]
        full = (q[0, 0] == 1.0 and q[1, 1] == 1.0 and q[2, 2] == 1.0 and q[0, 1] == 0.0
                and q[0, 2] == 0.0 and q[1, 0] == 0.0 and q[1, 2] == 0.0 and q[2, 0] == 0.0
                and q[2, 1] == 0.0)
        if not full:
            _sandwich(q, E, E)
        tr = E[0, 0] + E[1, 1] + E[2, 2]
        for a in range(3):
            for b in range(3):
                T[a, b] = 2.0 * mu[s] * E[a, b] + (lam[s] * tr if a == b else 0.0)
        if not full:
            _sandwich(q, T, T)
        ee = 0.0
        for a in range(3):
            for b in range(3):
                ee += E[a, b] * E[a, b]
                c = 0.0
                for k in range(3):
                    c += F[s, a, k] * T[k, b]
                P[s, a, b] = c
        energy_density[s] = mu[s] * ee + 0.5 * lam[s] * tr * tr


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def elastic_force(rows, V0, start, index, G, L, P, force):
    """f_s = sum_j V0_s V0_j (P_s L_s^T + P_j L_j^T) G_sj, added to the force of each row.

    A_s = P_s L_s^T is formed once per row first, so a pair costs one 3x3 load and one
    matrix-vector product instead of two of each."""
    n = rows.shape[0]
    A = np.empty((n, 3, 3))
    for s in prange(n):
        for a in range(3):
            for b in range(3):
                A[s, a, b] = P[s, a, 0] * L[s, b, 0] + P[s, a, 1] * L[s, b, 1] \
                    + P[s, a, 2] * L[s, b, 2]
    for s in prange(n):
        i = rows[s]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for k in range(start[s], start[s + 1]):
            t = np.uint32(index[k])  # unsigned: see kernels.py
            g0 = G[k, 0]
            g1 = G[k, 1]
            g2 = G[k, 2]
            w = V0[s] * V0[t]
            fx += w * ((A[s, 0, 0] + A[t, 0, 0]) * g0 + (A[s, 0, 1] + A[t, 0, 1]) * g1
                       + (A[s, 0, 2] + A[t, 0, 2]) * g2)
            fy += w * ((A[s, 1, 0] + A[t, 1, 0]) * g0 + (A[s, 1, 1] + A[t, 1, 1]) * g1
                       + (A[s, 1, 2] + A[t, 1, 2]) * g2)
            fz += w * ((A[s, 2, 0] + A[t, 2, 0]) * g0 + (A[s, 2, 1] + A[t, 2, 1]) * g1
                       + (A[s, 2, 2] + A[t, 2, 2]) * g2)
        force[i, 0] += fx
        force[i, 1] += fy
        force[i, 2] += fz


def elastic_energy(rest: RestConfiguration, x, lam, mu) -> float:
    """U = sum_s V0_s Psi(F_s) [J], for tests and diagnostics."""
    n = len(rest.particles)
    F = np.zeros((n, 3, 3))
    P = np.zeros((n, 3, 3))
    psi = np.zeros(n)
    deformation_gradient(x, rest.particles, rest.V0, rest.start, rest.index, rest.G, rest.L, F)
    stvk_stress(F, rest.Q, lam, mu, P, psi)
    return float(np.dot(rest.V0, psi))


class ElasticStress(Pass):
    """Deformation gradient, Green strain and St. Venant-Kirchhoff stress (Eq. (4))."""

    name = "elastic_stress"

    def __init__(self, rest, lam, mu, p_wave: float):
        self.rest = rest
        self.lam = lam
        self.mu = mu
        self.p_wave = float(p_wave)
        n = len(rest.particles)
        self.F = np.zeros((n, 3, 3))
        self.P = np.zeros((n, 3, 3))
        self.psi = np.zeros(n)

    def run(self, ctx):
        r = self.rest
        deformation_gradient(ctx.state.x, r.particles, r.V0, r.start, r.index, r.G, r.L, self.F,
                             ctx.box)
        stvk_stress(self.F, r.Q, self.lam, self.mu, self.P, self.psi)

    def dt_limits(self, ctx, v_max, a_max):
        # elastic CFL on the P-wave speed; the lightest, stiffest solid sets it
        # (docs/physics.md (Time step)).
        # A solid also carries the EOS pressure (the module docstring), so its
        # compressive waves run at about sqrt(c^2 + c_p^2), not max(c, c_p) as the acoustic
        # and elastic limits take together: the effective CFL number is then up to 1.16 x
        # 0.4 = 0.46 (duck_float; duck_sink 1.13x, duck_stream 1.05x). Kept, as it runs
        # stable: the duck scenes run whole at a CFL number of 0.6 too, and the sum would
        # cost duck_sink 13% more steps.
        return (("elastic", ctx.rule.cfl * ctx.h / (self.p_wave + v_max)),)


class ElasticForce(Pass):
    name = "elastic_force"

    def __init__(self, stress: ElasticStress):
        self.stress = stress

    def run(self, ctx):
        r = self.stress.rest
        elastic_force(r.particles, r.V0, r.start, r.index, r.G, r.L, self.stress.P,
                      ctx.state.force)


def build(scene, asm, earlier):
    stress = ElasticStress(asm.rest, asm.lame_lambda, asm.lame_mu, asm.p_wave_max)
    return [stress, ElasticForce(stress)]


# on its rest neighbour lists: no neighbour search; on wherever the scene has a solid
EFFECT = Effect(
    "elasticity", passes={"elastic_stress": "forces", "elastic_force": "forces"},
    table="physics.elasticity", when=lambda scene, asm: asm.rest is not None, build=build,
    reads=("x",), writes=("force",), doc="elastic forces inside solids, Eq. (4)")
