"""Smoothing kernels in 3D, written with the support radius ``H`` (W = 0 for r >= H).

Sign convention, written once for the whole package: for a pair (i, j) with
``x_ij = x_i - x_j`` and ``r = |x_ij|``,

    grad_i W_ij = W'(r) * x_ij / r = grad_factor(r) * x_ij,

and because W' <= 0 this vector points from i toward j. ``grad_i W_ij = -grad_j W_ji``.

Kernels (docs/physics.md (Kernel and density)):

* cubic spline (Monaghan 1992 in the support-radius form used by SPlisHSPlasH),
  ``k = 8/(pi H^3)``, ``q = r/H``.
* Müller, Charypar & Gross 2003, "Particle-based fluid simulation for interactive
  applications", SCA 2003: poly6 (density), spiky (its gradient, for pressure) and
  viscosity (its Laplacian, for viscosity).

A *kernel set* names the kernel used for each role (value, gradient, Laplacian). The
Laplacian role is either Müller's viscosity-kernel Laplacian or the Brookshaw (1985)
gradient-based Laplacian ``-2 r W'(r)/(r^2 + 0.01 H^2)``, which is positive everywhere
and, unlike the cubic spline's own second derivative, never changes sign.

Kernel ids are small integers so that one compiled pass serves every kernel; the
Python-level choice is by name through ``KERNEL_SETS``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

FLOAT = np.float64

CUBIC = 0
POLY6 = 1
SPIKY = 2
VISCOSITY = 3
#: Laplacian role only: Brookshaw's Laplacian built from the gradient kernel.
BROOKSHAW = 10

#: Numba ``fastmath`` flags of the loops over neighbour lists (density, forces, elastic
#: sums). ``reassoc`` lets LLVM split a sum over one particle's neighbours into SIMD lanes
#: (gathers of the neighbours' fields, then a tree reduction of the lanes), which a strict
#: left-to-right sum forbids; ``contract`` allows fused multiply-adds; ``arcp`` division
#: by multiplication with a reciprocal; ``nsz`` ignores the sign of zero. Sums change at
#: round-off level only. Left out on purpose: ``nnan`` and ``ninf`` (the health check
#: relies on NaN and inf propagating through the forces) and ``afn`` (approximate sqrt).
#: Each particle's sum is still made by one thread, in an order fixed by its own neighbour
#: row (LLVM's vector loop depends on the trip count, not on the thread), so results stay
#: independent of the thread count (``tests/unit/test_determinism.py``); they may differ in
#: the last bits between CPUs of different vector widths.
#:
#: The lane sums make the density and force passes and a whole step faster than strict
#: sums; the measured times are in ``docs/performance.md``.
#:
#: Stability checked on the hard case that round-off moves most,
#: the 1:1000 long two-fluid case of ``tests/physics/test_hard_cases.py`` (density-weighted interface,
#: 1 s), over initial positions perturbed by 1e-9 d (seeds 1-21 strict, 1-16 with the
#: flags): both give the same distribution (calm runs 2.5-4.8% and 2.4-6.8% peak compression,
#: energy growth at most 0.79% and 0.70%), and both blow up for the same seed 8 (55% and
#: 58%); strict sums blow up for seed 20 too. That case is fragile with either (see the
#: test), not made worse by the lane sums.
#:
#: A set, as Numba requires. Numba's cache keys each compiled loop on its own module's
#: source, not on these flags: after a change here delete the cached ``*.nbi``/``*.nbc``
#: files under ``sphsolid/`` (or touch the modules that import it), or the old loops keep
#: running.
PAIR_FASTMATH = {"reassoc", "contract", "arcp", "nsz"}

# Unsigned neighbour indices: the pair loops read each neighbour index as
# ``np.uint32(index[k])``. Numba indexes an array with a signed integer through Python's
# negative-index wraparound (a compare and a select per array and pair, in the vector
# loop); an unsigned index has none. The lists hold int32 indices >= 0, so the values
# are unchanged (bit for bit). The density pass, the fused pressure + viscosity pass and
# the superset filter are faster for it (``docs/performance.md``).

_PI = math.pi
_R_EPS = 1e-9  # relative to H: below this the gradient direction is undefined -> 0


@njit(cache=True, inline="always")
def w(kid, r, H):
    """Kernel value W(r) [1/m^3]."""
    if kid == CUBIC:
        # both pieces, then selects: no data-dependent branch in the pair loops (the
        # q <= 1/2 test goes either way from one neighbour to the next); same values
        q = r / H
        k = 8.0 / (_PI * H * H * H)
        t = 1.0 - q
        inner = k * (6.0 * q * q * q - 6.0 * q * q + 1.0)
        outer = 2.0 * k * t * t * t
        val = inner if q <= 0.5 else outer
        return val if r < H else 0.0
    if r >= H:
        return 0.0
    if kid == POLY6:
        t = H * H - r * r
        return 315.0 / (64.0 * _PI * H**9) * t * t * t
    if kid == SPIKY:
        t = H - r
        return 15.0 / (_PI * H**6) * t * t * t
    if kid == VISCOSITY:
        if r < _R_EPS * H:
            r = _R_EPS * H  # W_visc is singular at 0; never evaluated there in practice
        return 15.0 / (2.0 * _PI * H**3) * (
            -r**3 / (2.0 * H**3) + r * r / (H * H) + H / (2.0 * r) - 1.0)
    return 0.0


@njit(cache=True, inline="always")
def dw(kid, r, H):
    """Radial derivative W'(r) [1/m^4] (<= 0 for all kernels used for gradients)."""
    if kid == CUBIC:
        q = r / H  # branch-free, as in w()
        c = 48.0 / (_PI * H**4)
        t = 1.0 - q
        inner = c * q * (3.0 * q - 2.0)
        outer = -c * t * t
        val = inner if q <= 0.5 else outer
        return val if r < H else 0.0
    if r >= H:
        return 0.0
    if kid == POLY6:
        t = H * H - r * r
        return -945.0 / (32.0 * _PI * H**9) * r * t * t
    if kid == SPIKY:
        t = H - r
        return -45.0 / (_PI * H**6) * t * t
    if kid == VISCOSITY:
        if r < _R_EPS * H:
            return 0.0
        return 15.0 / (2.0 * _PI * H**3) * (
            -1.5 * r * r / H**3 + 2.0 * r / (H * H) - H / (2.0 * r * r))
    return 0.0


@njit(cache=True, inline="always")
def grad_factor(kid, r, H):
    """``W'(r)/r`` so that ``grad_i W_ij = grad_factor * x_ij``; 0 for coincident points."""
    if kid == CUBIC:
        # 0 beyond H (dw); coincident points by selects, not a branch: divide by H instead
        # of 0 there and discard the result
        near = r < _R_EPS * H
        g = dw(kid, r, H) / (H if near else r)
        return 0.0 if near else g
    if r < _R_EPS * H or r >= H:
        return 0.0
    return dw(kid, r, H) / r


@njit(cache=True, inline="always")
def laplacian(lap_kid, grad_kid, r, H):
    """Laplacian weight L(r) >= 0 used in ``sum_j V_j (A_j - A_i) L_ij ~ lap A``.

    The kernel choice is loop-invariant; the support test is a select, not a branch, so
    that pair loops can vectorize (``PAIR_FASTMATH``); the same values."""
    if lap_kid == VISCOSITY:
        val = 45.0 / (_PI * H**6) * (H - r)
    elif lap_kid == POLY6:
        val = -945.0 / (32.0 * _PI * H**9) * (H * H - r * r) * (3.0 * H * H - 7.0 * r * r)
    else:
        # Brookshaw 1985: -2 r W'(r) / (r^2 + 0.01 H^2); the 0.01 H^2 keeps coincident
        # pairs finite.
        val = -2.0 * r * dw(grad_kid, r, H) / (r * r + 0.01 * H * H)
    return val if r < H else 0.0


@dataclass(frozen=True)
class KernelSet:
    """Kernels per role. ``value`` for density and colour, ``gradient`` for forces."""

    name: str
    value: int
    gradient: int
    laplacian: int


KERNEL_SETS = {
    "cubic": KernelSet("cubic", CUBIC, CUBIC, BROOKSHAW),
    "mueller2003": KernelSet("mueller2003", POLY6, SPIKY, VISCOSITY),
}

#: Kernel functions by name, for tests and tools.
KERNEL_IDS = {"cubic": CUBIC, "poly6": POLY6, "spiky": SPIKY, "viscosity": VISCOSITY}


@njit(cache=True)
def lattice_sum(kid, d, H):
    """``sum_j W(x_i - x_j)`` over an infinite simple cubic lattice of spacing d (self included).

    Used to calibrate particle masses so that a lattice at rest has its rest density
    (docs/physics.md (Kernel identities)): ``m = rho0 / lattice_sum``.
    """
    n = int(math.ceil(H / d)) + 1
    s = 0.0
    for a in range(-n, n + 1):
        for b in range(-n, n + 1):
            for c in range(-n, n + 1):
                r = d * math.sqrt(a * a + b * b + c * c)
                s += w(kid, r, H)
    return s



# ------------------------------------------------------------------ periodic separations
def period_box(lower, upper, axes):
    """The ``box`` the pair loops take for a domain ``[lower, upper]`` [m] that wraps
    around on ``axes`` (0, 1, 2 for x, y, z): ``[Lx, Ly, Lz, 1/Lx, 1/Ly, 1/Lz]`` with both
    entries 0 on an axis that does not wrap; ``None`` (:data:`NO_PERIOD`) where no axis
    wraps."""
    if not axes:
        return NO_PERIOD
    box = np.zeros(6, dtype=FLOAT)
    for a in axes:
        L = float(upper[a]) - float(lower[a])
        box[a] = L
        box[3 + a] = 1.0 / L
    return box


#: The ``box`` of a domain that wraps on no axis. ``None``, not zeros: Numba compiles the
#: pair loops for it without the nearest-image arithmetic (:func:`minimum_image`).
NO_PERIOD = None


@njit(cache=True, inline="always")
def minimum_image(ex, ey, ez, box):
    """The separation ``(ex, ey, ez)`` [m] of a pair, moved by whole periods onto the
    nearest image on the axes that wrap (``box``: :func:`period_box`; an axis that does
    not wrap has ``L = 1/L = 0`` and keeps ``e`` exactly). A periodic axis is longer than
    2 H (the scene loader refuses shorter ones), so a pair closer than H has one image
    that close. With ``box`` None (no axis wraps) Numba prunes the arithmetic away at
    compile time: the loops of a scene without periodic axes are the plain ones."""
    if box is None:
        return ex, ey, ez
    # np.floor stays a float (math.floor would convert to an integer and back)
    ex -= box[0] * np.floor(ex * box[3] + 0.5)
    ey -= box[1] * np.floor(ey * box[4] + 0.5)
    ez -= box[2] * np.floor(ez * box[5] + 0.5)
    return ex, ey, ez
