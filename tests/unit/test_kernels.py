"""Kernel identities (docs/physics.md (Kernel and density; Kernel identities);
docs/validation.md (Kernel and unit identities)).

Every check here is computed from the package's kernel functions; the only numbers typed in
are the reference values of docs/physics.md and the tolerances, each explained where it is used.

Radial integrals use Gauss-Legendre quadrature on the pieces where each integrand is smooth
(breakpoints at H/4 and H/2, the cubic spline's joint). ``4 pi r^2 W(r)`` is a polynomial
for every kernel here (the viscosity kernel's ``H/(2r)`` singularity times ``r^2`` is ``r H/2``),
so 64 nodes per piece integrate it to rounding error; the Brookshaw Laplacian is a smooth
rational function on each piece and converges just as fast (checked below by doubling nodes).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sphsolid import kernels as K

H = 0.02  # m, support radius used for the continuum checks
KERNELS = sorted(K.KERNEL_IDS.items())
KERNEL_NAMES = [name for name, _ in KERNELS]
BREAKS = (0.0, 0.25, 0.5, 1.0)  # in units of H

# Radii (in units of H) away from 0, the cubic joint at 0.5 and the support edge.
RADII = (0.05, 0.1, 0.2, 0.3, 0.45, 0.55, 0.7, 0.8, 0.9, 0.97)


def radial_integral(f, H, n=64, breaks=BREAKS):
    """``int_0^H 4 pi r^2 f(r) dr`` for a scalar function f, piecewise Gauss-Legendre."""
    x, wts = np.polynomial.legendre.leggauss(n)
    total = 0.0
    for a, b in zip(breaks[:-1], breaks[1:]):
        a, b = a * H, b * H
        r = 0.5 * (b - a) * x + 0.5 * (b + a)
        vals = np.array([f(float(ri)) for ri in r])
        total += 0.5 * (b - a) * float(np.sum(wts * 4.0 * math.pi * r * r * vals))
    return total


# --------------------------------------------------------------------------- normalisation
@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_normalisation(name, kid):
    integral = radial_integral(lambda r: K.w(kid, r, H), H)
    assert integral == pytest.approx(1.0, rel=1e-6), name
    # independent of H: W scales as 1/H^3
    integral2 = radial_integral(lambda r: K.w(kid, r, 3.7 * H), 3.7 * H)
    assert integral2 == pytest.approx(1.0, rel=1e-6), name


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_normalisation_quadrature_converged(name, kid):
    """Doubling the nodes does not change the integral: the quadrature itself is exact enough."""
    a = radial_integral(lambda r: K.w(kid, r, H), H, n=32)
    b = radial_integral(lambda r: K.w(kid, r, H), H, n=64)
    assert abs(a - b) < 1e-12


# --------------------------------------------------------------------------- compact support
@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_compact_support(name, kid):
    for r in (H, H * (1 + 1e-12), 1.5 * H, 10 * H):
        assert K.w(kid, r, H) == 0.0
        assert K.dw(kid, r, H) == 0.0
        assert K.grad_factor(kid, r, H) == 0.0
    assert K.laplacian(K.VISCOSITY, kid, H, H) == 0.0
    assert K.laplacian(K.BROOKSHAW, kid, H, H) == 0.0
    assert K.laplacian(K.BROOKSHAW, kid, 2 * H, H) == 0.0


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_continuous_at_support_edge(name, kid):
    """All four kernels (and their derivatives) go to 0 at r -> H from below."""
    scale_w = abs(K.w(kid, 0.5 * H, H))
    scale_dw = abs(K.dw(kid, 0.5 * H, H))
    assert scale_w > 0 and scale_dw > 0
    prev = None
    for eps in (1e-2, 1e-4, 1e-6):
        wv = K.w(kid, H * (1 - eps), H)
        assert wv >= 0.0
        assert wv / scale_w < 20 * eps ** 2  # every kernel here vanishes at least quadratically
        assert abs(K.dw(kid, H * (1 - eps), H)) / scale_dw < 20 * eps
        if prev is not None:
            assert wv < prev
        prev = wv


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_kernel_positive_and_decreasing(name, kid):
    r = np.linspace(0.01, 0.999, 400) * H
    wv = np.array([K.w(kid, float(x), H) for x in r])
    dv = np.array([K.dw(kid, float(x), H) for x in r])
    assert np.all(wv > 0)
    assert np.all(np.diff(wv) < 0)
    assert np.all(dv <= 0)  # W' <= 0: the sign convention of kernels.py


# --------------------------------------------------------------------------- derivative
@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
@pytest.mark.parametrize("q", RADII)
def test_dw_matches_finite_difference(name, kid, q):
    r = q * H
    h = 1e-6 * H
    fd = (K.w(kid, r + h, H) - K.w(kid, r - h, H)) / (2 * h)
    assert K.dw(kid, r, H) == pytest.approx(fd, rel=1e-6, abs=0.0)


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
@pytest.mark.parametrize("q", RADII)
def test_grad_factor_is_dw_over_r(name, kid, q):
    r = q * H
    assert K.grad_factor(kid, r, H) == pytest.approx(K.dw(kid, r, H) / r, rel=1e-14)


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_grad_factor_zero_for_coincident_points(name, kid):
    assert K.grad_factor(kid, 0.0, H) == 0.0
    assert K.grad_factor(kid, 1e-12 * H, H) == 0.0  # below the 1e-9 H guard
    g = K.grad_factor(kid, 0.0, H) * np.zeros(3)
    assert np.all(np.isfinite(g)) and np.all(g == 0.0)


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_gradient_fd_in_3d(name, kid):
    """grad_i W_ij = grad_factor * x_ij equals the finite-difference gradient of W(|x_i - x_j|)."""
    rng = np.random.default_rng(kid + 1)
    for _ in range(20):
        xi = rng.uniform(-0.5, 0.5, 3) * H
        xj = rng.uniform(-0.5, 0.5, 3) * H
        xij = xi - xj
        r = float(np.linalg.norm(xij))
        if not 0.05 * H < r < 0.97 * H:
            continue
        g = K.grad_factor(kid, r, H) * xij
        h = 1e-6 * H
        fd = np.empty(3)
        for a in range(3):
            e = np.zeros(3)
            e[a] = h
            fd[a] = (K.w(kid, float(np.linalg.norm(xij + e)), H)
                     - K.w(kid, float(np.linalg.norm(xij - e)), H)) / (2 * h)
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6 * float(np.linalg.norm(g)))


@pytest.mark.parametrize("name,kid", KERNELS, ids=KERNEL_NAMES)
def test_gradient_antisymmetry(name, kid):
    rng = np.random.default_rng(100 + kid)
    x = rng.uniform(0.0, 1.5 * H, size=(30, 3))
    for i in range(len(x)):
        for j in range(len(x)):
            xij = x[i] - x[j]
            xji = x[j] - x[i]
            gij = K.grad_factor(kid, float(np.linalg.norm(xij)), H) * xij
            gji = K.grad_factor(kid, float(np.linalg.norm(xji)), H) * xji
            np.testing.assert_array_equal(gij, -gji)
            # grad_i W_ij points from i toward j (or is 0)
            assert np.dot(gij, x[j] - x[i]) >= 0.0


# --------------------------------------------------------------------------- Laplacian
LAPLACIANS = [("viscosity", K.VISCOSITY, K.VISCOSITY), ("brookshaw_cubic", K.BROOKSHAW, K.CUBIC)]


@pytest.mark.parametrize("name,lap,grad", LAPLACIANS, ids=[n for n, _, _ in LAPLACIANS])
def test_laplacian_weights_non_negative(name, lap, grad):
    r = np.concatenate([[0.0, 1e-12 * H], np.linspace(1e-4, 1.0, 500) * H])
    L = np.array([K.laplacian(lap, grad, float(x), H) for x in r])
    assert np.all(np.isfinite(L))
    assert np.all(L >= 0.0)
    # strictly positive inside the support for r > 0 (at r = 0 the cubic W'(0) = 0)
    assert np.all(L[1:-1] > 0.0)
    assert L[-1] == 0.0          # r = H


def test_viscosity_laplacian_reproduces_lap_r2():
    """sum_j V_j (A_j - A_i) L_ij with A = |x|^2 at x_i = 0 -> int r^2 L dV = lap |x|^2 = 6."""
    val = radial_integral(lambda r: r * r * K.laplacian(K.VISCOSITY, K.VISCOSITY, r, H), H)
    assert val == pytest.approx(6.0, rel=1e-2)
    # it is in fact exact for Müller's viscosity Laplacian: 180 (1/5 - 1/6) = 6
    assert val == pytest.approx(6.0, rel=1e-9)


def test_brookshaw_laplacian_reproduces_lap_r2():
    """Brookshaw's L = -2 r W'/(r^2 + 0.01 H^2) with the cubic gradient.

    Without the regulariser, int r^2 (-2 W'/r) dV = 6 int W dV = 6 exactly (integration by
    parts), which is checked first with the package's own dw. The regulariser multiplies the
    integrand by r^2/(r^2 + 0.01 H^2) < 1, so the integral is strictly below 6. For the
    cubic spline it comes out about 3.7% low (5.78); we accept a deficit between 0 and 5%,
    an honest band around that and well below the 1% asked of an unregularised weight.
    """
    unreg = radial_integral(lambda r: r * r * (-2.0 * K.dw(K.CUBIC, r, H) / r), H)
    assert unreg == pytest.approx(6.0, rel=1e-6)
    f = lambda r: r * r * K.laplacian(K.BROOKSHAW, K.CUBIC, r, H)  # noqa: E731
    val = radial_integral(f, H)
    assert radial_integral(f, H, n=128) == pytest.approx(val, rel=1e-10)  # quadrature converged
    assert val < 6.0
    assert val > 6.0 * (1 - 0.05)
    # independent of H (the regulariser is relative to H)
    val2 = radial_integral(lambda r: r * r * K.laplacian(K.BROOKSHAW, K.CUBIC, r, 5 * H), 5 * H)
    assert val2 == pytest.approx(val, rel=1e-9)


def test_brookshaw_matches_its_formula():
    """Brookshaw's L = -2 r W'/(r^2 + 0.01 H^2) (docs/physics.md (Kernel and density)), with W'
    taken by central differences of the kernel's values (not the package's own dw, which
    the weight is made from)."""
    for q in RADII:
        r = q * H
        e = 1e-6 * H
        dw_fd = (K.w(K.CUBIC, r + e, H) - K.w(K.CUBIC, r - e, H)) / (2.0 * e)
        expect = -2.0 * r * dw_fd / (r * r + 0.01 * H * H)
        scale = 2.0 * H * abs(K.dw(K.CUBIC, 0.5 * H, H)) / (0.26 * H * H)  # L at r = H/2
        assert K.laplacian(K.BROOKSHAW, K.CUBIC, r, H) == pytest.approx(expect, rel=1e-6,
                                                                        abs=1e-9 * scale)
    # finite at coincident points thanks to the regulariser (and 0 there: W'(0) = 0 for cubic)
    assert K.laplacian(K.BROOKSHAW, K.CUBIC, 0.0, H) == 0.0


# --------------------------------------------------------------------------- lattice identities
def lattice_offsets(d, H):
    """Offsets x_j - x_i of every lattice site with |x_j - x_i| < H plus a margin (self included)."""
    n = int(math.ceil(H / d)) + 1
    a = np.arange(-n, n + 1)
    g = np.stack(np.meshgrid(a, a, a, indexing="ij"), axis=-1).reshape(-1, 3)
    return g * d


D = 0.01  # m, lattice spacing


@pytest.mark.parametrize("ratio,expected", [(2.0, 1.0000), (2.6, 0.9973)])
def test_lattice_sum_cubic(ratio, expected):
    Hl = ratio * D
    s = K.lattice_sum(K.CUBIC, D, Hl)
    assert s * D ** 3 == pytest.approx(expected, abs=1e-3)
    # the same sum computed here, site by site
    off = lattice_offsets(D, Hl)
    mine = sum(K.w(K.CUBIC, float(np.linalg.norm(o)), Hl) for o in off)
    assert mine == pytest.approx(s, rel=1e-12)


@pytest.mark.parametrize("ratio,expected,count", [(2.0, 1.0098, 26), (2.5, 0.9954, 80)])
def test_lattice_sum_poly6_and_neighbour_count(ratio, expected, count):
    Hl = ratio * D
    assert K.lattice_sum(K.POLY6, D, Hl) * D ** 3 == pytest.approx(expected, abs=1e-3)
    off = lattice_offsets(D, Hl)
    r = np.linalg.norm(off, axis=1)
    assert int(np.sum((r > 0) & (r < Hl))) == count  # docs/physics.md (Kernel identities)


@pytest.mark.parametrize("ratio,diag_tol", [(2.0, 0.025), (2.6, 0.007)])
def test_lattice_gradient_identities_cubic(ratio, diag_tol):
    Hl = ratio * D
    V = D ** 3
    off = lattice_offsets(D, Hl)      # x_j - x_i
    xij = -off                        # x_i - x_j
    gsum = np.zeros(3)
    gabs = 0.0
    T = np.zeros((3, 3))
    for o, x in zip(off, xij):
        r = float(np.linalg.norm(x))
        g = K.grad_factor(K.CUBIC, r, Hl) * x   # grad_i W_ij
        gsum += V * g
        gabs += V * float(np.linalg.norm(g))
        T += V * np.outer(o, g)
    assert gabs > 0
    # sum_j V grad_i W_ij = 0 on a symmetric lattice
    assert float(np.linalg.norm(gsum)) <= 1e-10 * gabs
    # sum_j V (x_j - x_i) (x) grad_i W_ij ~ I
    np.testing.assert_allclose(np.diag(T), 1.0, rtol=diag_tol)
    off_diag = T - np.diag(np.diag(T))
    assert np.max(np.abs(off_diag)) < 1e-12
    # the three diagonal entries are equal by cubic symmetry
    assert np.ptp(np.diag(T)) < 1e-12
    # docs/physics.md (Kernel identities): 1.020 at H = 2d, 0.994 at H = 2.6d
    assert T[0, 0] == pytest.approx({2.0: 1.020, 2.6: 0.994}[ratio], abs=1e-3)
