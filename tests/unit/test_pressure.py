"""WCSPH pressure (paper Eq. (6)), the equations of state, and momentum conservation of
every pair force (pressure, Eq. (7) viscosity, Monaghan 1992 artificial viscosity).

* A linear pressure field on an interior simple-cubic lattice must give ``F_i/V_i = -grad P``
  up to the lattice identity factor ``sum_j V (x_j - x_i)_a (grad_i W_ij)_a`` (1.020 for the
  cubic spline with H = 2d, docs/physics.md (Kernel identities)), which the test
  recomputes with numpy. The same lattice shows that the paper's printed 1/2
  (docs/physics.md (Pressure)) would halve the gradient.
* The EOS is checked against its formulas, its negative-pressure policy and its per-phase
  rest density (docs/physics.md (Pressure)).
* Every pair term is antisymmetric in (i, j), so over a random cloud without walls the
  forces sum to zero to rounding.
* The density-weighted pair pressure between two fluids (Adami, Hu & Adams 2013, Eq. (7);
  ``physics.pressure.interface``): it conserves momentum, gives no force in a uniform
  pressure across a 1:1000 interface, equals Eq. (6) to round-off where all fluid has one
  density (solids of any density included), scales the water's push on a light particle by
  exactly 2 rho_l / (rho_l + rho_w), and is the pass a two-fluid scene gets.
"""
from __future__ import annotations

import numpy as np
import pytest

from sphsolid.kernels import CUBIC, KERNEL_SETS, dw, lattice_sum
from sphsolid.neighbors import brute_force_neighbors
from sphsolid.physics.artificial_viscosity_monaghan1992 import artificial_viscosity_force
from sphsolid.physics.pressure_wcsph import (EOS_MODELS, equation_of_state, pressure_force,
                                             pressure_force_density_weighted)
from sphsolid.physics.viscosity_paper import viscosity_force


def lattice(n: int, d: float) -> np.ndarray:
    """n^3 simple-cubic lattice sites of spacing d, (n^3, 3)."""
    a = (np.arange(n) + 0.5) * d
    g = np.meshgrid(a, a, a, indexing="ij")
    return np.ascontiguousarray(np.stack([c.ravel() for c in g], axis=1))



def rest_lattice(ks, n: int, d: float):
    """An n^3 lattice at rest with H = 2d: (x, volumes 1/delta0, CSR start, index, H)."""
    H = 2.0 * d
    x = lattice(n, d)
    volume = np.full(len(x), 1.0 / lattice_sum(ks.value, d, H))
    start, index = brute_force_neighbors(x, H, 0)
    return x, volume, start, index, H

def interior(x: np.ndarray, d: float, n: int, margin: int) -> np.ndarray:
    """Indices of the sites at least ``margin`` lattice spacings from every face."""
    k = np.rint(x / d - 0.5).astype(int)
    return np.nonzero(np.all((k >= margin) & (k <= n - 1 - margin), axis=1))[0]


# --------------------------------------------------------------------------- grad P on a lattice
def identity_factor(kid: int, d: float, H: float, V: float) -> np.ndarray:
    """``M_ab = sum_j V (x_j - x_i)_a (grad_i W_ij)_b`` over an infinite lattice (numpy)."""
    m = int(np.ceil(H / d)) + 1
    r = np.arange(-m, m + 1) * d
    off = np.stack([c.ravel() for c in np.meshgrid(r, r, r, indexing="ij")], axis=1)  # x_j - x_i
    dist = np.linalg.norm(off, axis=1)
    M = np.zeros((3, 3))
    for o, rr in zip(off, dist):
        if 0.0 < rr < H:
            grad = dw(kid, float(rr), H) / rr * (-o)  # grad_i W_ij = W'(r) x_ij / r, x_ij = -o
            M += V * np.outer(o, grad)
    return M


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_linear_pressure_field_gives_minus_grad_p(axis):
    d = 0.01
    H = 2.0 * d
    n = 9
    kid = KERNEL_SETS["cubic"].gradient
    assert kid == CUBIC
    x = lattice(n, d)
    V = 1.0 / lattice_sum(KERNEL_SETS["cubic"].value, d, H)
    volume = np.full(len(x), V)
    G = np.zeros(3)
    G[axis] = 4.0e4                      # Pa/m
    G[(axis + 1) % 3] = -1.5e4           # a second, smaller component: the whole vector counts
    P0 = 2.0e3                           # Pa: the constant part must not produce a force
    pressure = P0 + x @ G
    start, index = brute_force_neighbors(x, H, 0)
    force = np.zeros_like(x)
    pressure_force(kid, H, 0, x, volume, pressure, start, index, force)

    inner = interior(x, d, n, margin=int(np.ceil(H / d)))
    assert len(inner) == (n - 4) ** 3
    f_per_v = force[inner] / volume[inner, None]

    # the lattice identity: F_i / V_i = -M^T G with M the (diagonal) identity matrix
    M = identity_factor(kid, d, H, V)
    np.testing.assert_allclose(M - np.diag(np.diag(M)), 0.0, atol=1e-12)
    factor = M[0, 0]
    np.testing.assert_allclose(np.diag(M), factor, rtol=1e-12)
    assert factor == pytest.approx(1.020, abs=1e-3)  # docs/physics.md (Kernel identities)
    np.testing.assert_allclose(f_per_v, np.broadcast_to(-factor * G, f_per_v.shape), rtol=0,
                               atol=1e-9 * np.linalg.norm(G))

    # the consistent form is -grad P within 2.5% for every interior particle
    err = np.linalg.norm(f_per_v + G[None, :], axis=1) / np.linalg.norm(G)
    assert err.max() < 0.025, err.max()

    # the paper's printed factor 1/2 (docs/physics.md (Pressure)) would give half of
    # grad P: ~50% off.
    # This is the deviation documented in pressure_wcsph.py: the consistent form has no 1/2.
    err_half = np.linalg.norm(0.5 * f_per_v + G[None, :], axis=1) / np.linalg.norm(G)
    assert np.all(np.abs(err_half - 0.5) < 0.025), err_half
    assert err_half.min() > 0.45


def test_constant_pressure_gives_no_interior_force():
    d = 0.02
    H = 2.0 * d
    n = 8
    x = lattice(n, d)
    volume = np.full(len(x), 1.0 / lattice_sum(CUBIC, d, H))
    start, index = brute_force_neighbors(x, H, 0)
    force = np.zeros_like(x)
    pressure_force(CUBIC, H, 0, x, volume, np.full(len(x), 7.5e3), start, index, force)
    inner = interior(x, d, n, 2)
    scale = 2 * 7.5e3 * volume[0] / d  # the size of a single pair term's force density
    assert np.abs(force[inner] / volume[inner, None]).max() < 1e-9 * scale
    # at the lattice's faces a constant pressure pushes outward (no walls here)
    k = np.rint(x / d - 0.5).astype(int)
    low_x = np.nonzero((k[:, 0] == 0) & np.all((k[:, 1:] >= 2) & (k[:, 1:] <= n - 3), axis=1))[0]
    assert np.all(force[low_x, 0] < 0.0)


# --------------------------------------------------------------------------- viscosity, Eq. (7)
@pytest.mark.parametrize("kernel_set,tol", [("cubic", 0.015), ("mueller2003", 0.03)])
def test_viscous_force_is_mu_times_the_laplacian_of_v(kernel_set, tol):
    """Eq. (7) on a lattice: in a quadratic velocity field the force density F_i / V_i of
    an interior particle is mu lap v, the Navier-Stokes viscous term, in every component
    (measured ratios 0.9916 with Brookshaw's Laplacian of the cubic spline, 0.9786 with
    Müller's viscosity kernel: the lattice's discretisation error at H = 2d). A linear
    field (uniform shear) has no viscous force. A lost factor 1/2 in the mean viscosity,
    a flipped sign or a Laplacian of the wrong kernel fails it."""
    ks = KERNEL_SETS[kernel_set]
    d, n = 0.01, 12
    x, volume, start, index, H = rest_lattice(ks, n, d)
    mu = 1.0e-3  # Pa s
    viscosity = np.full(len(x), mu)
    c = x - x.mean(axis=0)
    A = 3.0  # 1/(m s)
    v = np.stack([A * (c ** 2).sum(axis=1), -A * c[:, 0] ** 2, A * c[:, 1] * c[:, 2]], axis=1)
    lap_v = np.array([6.0 * A, -2.0 * A, 0.0])  # 1/(m s)
    force = np.zeros_like(x)
    viscosity_force(ks.laplacian, ks.gradient, H, 0, x, v, volume, viscosity, start, index,
                    force)
    inner = interior(x, d, n, 2)
    got = force[inner] / volume[inner, None]  # N/m^3
    assert np.abs(got - mu * lap_v).max() <= tol * mu * np.abs(lap_v).max()
    # uniform shear and rotation plus a translation: no viscous force
    v = np.stack([A * c[:, 2], A * c[:, 0] + 0.5, -A * c[:, 1]], axis=1)
    force = np.zeros_like(x)
    viscosity_force(ks.laplacian, ks.gradient, H, 0, x, v, volume, viscosity, start, index,
                    force)
    assert np.abs(force[inner] / volume[inner, None]).max() < 1e-10 * mu * A / d




def test_the_pair_viscosity_is_the_arithmetic_mean():
    """Eq. (7)'s pair viscosity is (mu_i + mu_j) / 2: one particle of mu_i in a medium of
    mu_o feels exactly the force it would feel with both at (mu_i + mu_o) / 2 (a geometric
    or harmonic mean, which also conserve momentum, would not: at 1 : 9 they give 0.6x and
    0.36x of it). The single-mu tests cannot tell the means apart."""
    ks = KERNEL_SETS["cubic"]
    x, volume, start, index, H = rest_lattice(ks, 8, 0.01)
    c = x - x.mean(axis=0)
    v = np.stack([3.0 * (c ** 2).sum(axis=1), -c[:, 0] ** 2, c[:, 1] * c[:, 2]], axis=1)
    i = int(np.argmin(np.linalg.norm(c, axis=1)))
    mu_i, mu_o = 1.0e-3, 9.0e-3
    mixed = np.full(len(x), mu_o)
    mixed[i] = mu_i
    mean = np.full(len(x), 0.5 * (mu_i + mu_o))
    f_mixed, f_mean = np.zeros_like(x), np.zeros_like(x)
    viscosity_force(ks.laplacian, ks.gradient, H, 0, x, v, volume, mixed, start, index,
                    f_mixed)
    viscosity_force(ks.laplacian, ks.gradient, H, 0, x, v, volume, mean, start, index, f_mean)
    assert np.abs(f_mean[i]).max() > 0.0
    np.testing.assert_allclose(f_mixed[i], f_mean[i], rtol=1e-12,
                               atol=1e-12 * np.abs(f_mean[i]).max())


@pytest.mark.parametrize("kernel_set", ["cubic", "mueller2003"])
def test_a_wall_drags_like_resting_fluid_of_the_particle_s_own_viscosity(kernel_set):
    """No-slip walls in Eq. (7): a wall particle is at rest and takes the fluid particle's
    own viscosity. A slab sliding at U over two wall layers then feels exactly the force it
    would feel over two layers of resting fluid particles of that viscosity and the walls'
    volume: same forces to round-off, a drag against U on the layers within H of the wall
    and none above. Dropping the wall pairs, or giving them mu_b = 0 or the walls' stored
    velocity, fails it."""
    ks = KERNEL_SETS[kernel_set]
    d = 0.01
    H = 2.0 * d
    g = lattice(8, d)
    walls = g[g[:, 2] < 2 * d]
    fluid = g[g[:, 2] >= 2 * d]
    x = np.ascontiguousarray(np.vstack([walls, fluid]))
    nb = len(walls)
    vol = np.full(len(x), 1.0 / lattice_sum(ks.value, d, H))
    vol[:nb] *= 0.9  # any wall volume: the resting fluid copy has the same
    mu = 2.0e-3
    viscosity = np.full(len(x), mu)
    viscosity[:nb] = 123.0  # never read for a wall pair: the fluid particle's own mu is
    v = np.zeros_like(x)
    U = 0.3
    v[nb:, 0] = U
    v[:nb] = 7.0  # a wall's stored velocity is dropped: walls are at rest
    f_wall = np.zeros_like(x)
    start, index = brute_force_neighbors(x, H, nb)
    viscosity_force(ks.laplacian, ks.gradient, H, nb, x, v, vol, viscosity, start, index,
                    f_wall)
    still = v.copy()
    still[:nb] = 0.0
    resting = viscosity.copy()
    resting[:nb] = mu
    f_fluid = np.zeros_like(x)
    start, index = brute_force_neighbors(x, H, 0)
    viscosity_force(ks.laplacian, ks.gradient, H, 0, x, still, vol, resting, start, index,
                    f_fluid)
    fx = f_wall[nb:, 0]
    np.testing.assert_allclose(f_wall[nb:], f_fluid[nb:], rtol=0.0,
                               atol=1e-12 * np.abs(fx).max())
    z = x[nb:, 2]
    near = z < 1.5 * d + H - 1e-9  # within H of the top wall layer (z = 1.5 d)
    inner = np.all((x[nb:, :2] > H) & (x[nb:, :2] < 8 * d - H), axis=1)
    assert (fx[near & inner] < 0.0).all()
    assert np.abs(fx[~near & inner & (z < 8 * d - H)]).max() < 1e-10 * np.abs(fx).max()


# --------------------------------------------------------------------------- equation of state
C = 12.0
C2 = C * C
GAMMA = 7.0


def eos(name, density, rest_density, clamp, nb=0, gamma=GAMMA):
    pressure = np.full(len(density), -123.0)  # a sentinel: walls [0, nb) must stay untouched
    equation_of_state(EOS_MODELS[name], C2, gamma, clamp, nb, np.asarray(density, float),
                      np.asarray(rest_density, float), pressure)
    return pressure


RHO = np.array([950.0, 990.0, 1000.0, 1003.0, 1050.0, 1200.0])


def test_linear_eos():
    p = eos("linear", RHO, np.full(len(RHO), 1000.0), clamp=False)
    np.testing.assert_allclose(p, C2 * (RHO - 1000.0), rtol=1e-14, atol=1e-9)
    assert p[0] < 0.0 and p[1] < 0.0  # signed with clamp off


def test_tait_eos():
    rho0 = 1000.0
    p = eos("tait", RHO, np.full(len(RHO), rho0), clamp=False)
    expected = rho0 * C2 / GAMMA * ((RHO / rho0) ** GAMMA - 1.0)
    np.testing.assert_allclose(p, expected, rtol=1e-13, atol=1e-9)
    assert p[0] < 0.0
    # a different exponent is honoured
    p3 = eos("tait", RHO, np.full(len(RHO), rho0), clamp=False, gamma=3.0)
    np.testing.assert_allclose(p3, rho0 * C2 / 3.0 * ((RHO / rho0) ** 3 - 1.0), rtol=1e-13,
                               atol=1e-9)
    # for a small compression Tait is linear with the same c: dP/drho = c^2 at rho0
    eps = 1e-7
    p_small = eos("tait", [rho0 * (1 + eps)], [rho0], clamp=False)[0]
    assert p_small == pytest.approx(C2 * rho0 * eps, rel=1e-5)


@pytest.mark.parametrize("name", ["linear", "tait"])
def test_negative_pressure_policy(name):
    rho0 = np.full(len(RHO), 1000.0)
    signed = eos(name, RHO, rho0, clamp=False)
    clamped = eos(name, RHO, rho0, clamp=True)
    neg = signed < 0.0
    assert neg.sum() == 2
    np.testing.assert_array_equal(clamped[neg], 0.0)
    np.testing.assert_array_equal(clamped[~neg], signed[~neg])
    assert np.all(clamped >= 0.0)


def test_eos_skips_walls():
    p = eos("linear", [1100.0, 1100.0, 1100.0], [0.0, 1000.0, 1000.0], clamp=True, nb=1)
    assert p[0] == -123.0
    np.testing.assert_allclose(p[1:], C2 * 100.0)


def test_eos_uses_each_particles_rest_density():
    rest = np.array([1000.0, 10000.0])
    rho = 1.01 * rest  # the same relative compression
    tait = eos("tait", rho, rest, clamp=False)
    # B_i = rho0_i c^2 / gamma: the heavy phase is ten times stiffer at equal compression
    assert tait[1] / tait[0] == pytest.approx(10.0, rel=1e-12)
    np.testing.assert_allclose(tait, rest * C2 / GAMMA * (1.01 ** GAMMA - 1.0), rtol=1e-13)
    lin = eos("linear", rho, rest, clamp=False)
    # linear: P = c^2 (rho - rho0_i) with one c for all phases
    np.testing.assert_allclose(lin, C2 * (rho - rest), rtol=1e-13)
    assert lin[1] / lin[0] == pytest.approx(10.0, rel=1e-12)
    # the rest state of each phase has zero pressure (not the other phase's rest density)
    np.testing.assert_array_equal(eos("tait", rest, rest, clamp=False), 0.0)
    np.testing.assert_array_equal(eos("linear", rest, rest, clamp=False), 0.0)


# --------------------------------------------------------------------------- momentum
def random_cloud(seed: int, n: int = 400):
    rng = np.random.default_rng(seed)
    L = 1.0
    H = 0.27  # ~35 neighbours on average
    x = rng.uniform(0.0, L, size=(n, 3))
    mass = rng.uniform(0.5, 2.0, n)
    density = rng.uniform(800.0, 1200.0, n)
    return dict(
        rng=rng, H=H, x=x, v=rng.normal(0.0, 2.0, size=(n, 3)),
        mass=mass, density=density, rest_density=rng.choice([100.0, 1000.0, 10000.0], n),
        volume=rng.uniform(0.5, 2.0, n) * (L ** 3 / n),
        pressure=rng.normal(0.0, 1.0e4, n),     # signed, as with negative_pressure = "allow"
        viscosity=rng.uniform(1e-3, 1.0, n),
    )


def total_and_scale(force):
    return np.abs(force.sum(axis=0)).max(), np.linalg.norm(force, axis=1).sum()


@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pair_forces_conserve_momentum(kernel_set, seed):
    ks = KERNEL_SETS[kernel_set]
    c = random_cloud(seed)
    x, H = c["x"], c["H"]
    start, index = brute_force_neighbors(x, H, 0)
    assert np.diff(start).mean() > 20  # a real neighbourhood, not isolated points

    f = np.zeros_like(x)
    pressure_force(ks.gradient, H, 0, x, c["volume"], c["pressure"], start, index, f)
    tot, scale = total_and_scale(f)
    assert scale > 0.0
    assert tot <= 1e-12 * scale, ("pressure", tot / scale)

    f = np.zeros_like(x)
    viscosity_force(ks.laplacian, ks.gradient, H, 0, x, c["v"], c["volume"], c["viscosity"],
                    start, index, f)
    tot, scale = total_and_scale(f)
    assert scale > 0.0
    assert tot <= 1e-12 * scale, ("viscosity", tot / scale)

    f = np.zeros_like(x)
    artificial_viscosity_force(ks.gradient, H, 0.5, 30.0, 0, x, c["v"], c["mass"], c["density"],
                               c["rest_density"], c["volume"], start, index, f)
    tot, scale = total_and_scale(f)
    assert scale > 0.0
    assert tot <= 1e-12 * scale, ("artificial_viscosity", tot / scale)


@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
def test_forces_accumulate(kernel_set):
    """Each force pass adds to the accumulator (the body force resets it), so passes compose."""
    ks = KERNEL_SETS[kernel_set]
    c = random_cloud(5, n=200)
    x, H = c["x"], c["H"]
    start, index = brute_force_neighbors(x, H, 0)
    base = c["rng"].normal(size=x.shape)
    alone = np.zeros_like(x)
    pressure_force(ks.gradient, H, 0, x, c["volume"], c["pressure"], start, index, alone)
    acc = base.copy()
    pressure_force(ks.gradient, H, 0, x, c["volume"], c["pressure"], start, index, acc)
    np.testing.assert_allclose(acc, base + alone, rtol=1e-12, atol=1e-12 * np.abs(alone).max())


@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
@pytest.mark.parametrize("nb", [0, 40])
def test_fused_pressure_and_viscosity_equal_the_two_passes(kernel_set, nb):
    """The one-traversal pass the step uses when a scene has both effects gives the forces
    of ``pressure_force`` then ``artificial_viscosity_force`` (walls included: the first
    ``nb`` particles act as boundary) to round-off. Not bit for bit: the loops are
    vectorized with ``kernels.PAIR_FASTMATH``, and LLVM forms fused multiply-adds and
    lane sums differently in the two loop bodies (measured: 2.3e-13 N of forces of 850 N,
    a relative 3.6e-14; the bound is 1e-13 relative to the largest force)."""
    from sphsolid.physics.pressure_av_fused import pressure_and_viscosity_force
    ks = KERNEL_SETS[kernel_set]
    c = random_cloud(7, n=300)
    x, H = c["x"], c["H"]
    start, index = brute_force_neighbors(x, H, nb)
    base = c["rng"].normal(size=x.shape)
    two = base.copy()
    pressure_force(ks.gradient, H, nb, x, c["volume"], c["pressure"], start, index, two)
    artificial_viscosity_force(ks.gradient, H, 0.3, 25.0, nb, x, c["v"], c["mass"],
                               c["density"], c["rest_density"], c["volume"], start, index, two)
    one = base.copy()
    pressure_and_viscosity_force(ks.gradient, H, 0.3, 25.0, nb, x, c["v"], c["mass"],
                                 c["density"], c["rest_density"], c["volume"], c["pressure"],
                                 start, index, one)
    assert np.abs(two - base).max() > 0.0
    np.testing.assert_allclose(one, two, rtol=0.0, atol=1e-13 * np.abs(two).max())


# --------------------------------------------------------------------------- density-weighted pairs
def weighted(c, x, H, kid, start, index, nb=0):
    f = np.zeros_like(x)
    pressure_force_density_weighted(kid, H, nb, x, c["volume"], c["pressure"], c["rest_density"],
                                    c["kind"], start, index, f)
    return f


@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_density_weighted_pair_pressure_conserves_momentum(kernel_set, seed):
    """Fluids of rest density 1, 100 and 1000 and solids mixed at random: sum F = 0."""
    ks = KERNEL_SETS[kernel_set]
    c = random_cloud(seed)
    c["rest_density"] = c["rng"].choice([1.0, 100.0, 1000.0], len(c["x"]))
    c["kind"] = c["rng"].choice([0, 0, 1], len(c["x"])).astype(np.int8)
    x, H = c["x"], c["H"]
    start, index = brute_force_neighbors(x, H, 0)
    f = weighted(c, x, H, ks.gradient, start, index)
    tot, scale = total_and_scale(f)
    assert scale > 0.0
    assert tot <= 1e-12 * scale, tot / scale
    # and the weighting did act: the result differs from Eq. (6)'s mean
    f0 = np.zeros_like(x)
    pressure_force(ks.gradient, H, 0, x, c["volume"], c["pressure"], start, index, f0)
    assert np.abs(f - f0).max() > 1e-3 * np.abs(f0).max()


@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
def test_density_weighted_is_eq6_for_one_fluid_density(kernel_set):
    """The limit rho_i = rho_j: one fluid density, solids of two other densities, walls: the
    force of pressure_force (every pair takes the mean), to round-off. Not bit for bit:
    both loops are vectorized (``kernels.PAIR_FASTMATH``) and LLVM fuses multiply-adds
    differently in the two bodies (measured 4.5e-13 N at most; bound 1e-13 of the largest
    force). A pair wrongly weighted would be off by (P_i - P_j)(rho_i - rho_j)/(rho_i +
    rho_j), orders of magnitude more."""
    ks = KERNEL_SETS[kernel_set]
    c = random_cloud(7)
    n = len(c["x"])
    kind = c["rng"].choice([0, 1], n).astype(np.int8)
    rest = np.where(kind == 0, 1000.0, c["rng"].choice([10.0, 1.0e5], n))
    c["rest_density"], c["kind"] = rest, kind
    x, H = c["x"], c["H"]
    nb = 40  # the first 40 points act as walls
    start, index = brute_force_neighbors(x, H, nb)
    f0 = np.zeros_like(x)
    pressure_force(ks.gradient, H, nb, x, c["volume"], c["pressure"], start, index, f0)
    f = weighted(c, x, H, ks.gradient, start, index, nb)
    np.testing.assert_allclose(f, f0, rtol=0.0, atol=1e-13 * np.abs(f0).max())


def two_phase_lattice(n=8, d=0.02, rho_w=1000.0, rho_l=1.0):
    """Water in the lower half (k_z < n/2) of an n^3 lattice, a light fluid above."""
    x = lattice(n, d)
    k = np.rint(x / d - 0.5).astype(int)
    heavy = k[:, 2] < n // 2
    rest = np.where(heavy, rho_w, rho_l)
    return x, k, heavy, rest


def test_density_weighted_uniform_pressure_gives_no_force_across_the_interface():
    d, n = 0.02, 8
    H = 2.0 * d
    x, k, heavy, rest = two_phase_lattice(n, d)
    V = 1.0 / lattice_sum(CUBIC, d, H)
    c = {"volume": np.full(len(x), V), "pressure": np.full(len(x), 7.5e3),
         "rest_density": rest, "kind": np.zeros(len(x), np.int8)}
    start, index = brute_force_neighbors(x, H, 0)
    f = weighted(c, x, H, CUBIC, start, index)
    inner = interior(x, d, n, 2)  # includes both layers either side of the interface
    assert heavy[inner].any() and (~heavy[inner]).any()
    scale = 2 * 7.5e3 * V / d
    assert np.abs(f[inner] / V).max() < 1e-9 * scale


def test_density_weighted_scales_the_heavy_push_on_a_light_particle():
    """Light fluid at P = 0 over water with pressure noise: the water's push on each light
    particle is Eq. (6)'s times 2 rho_l / (rho_l + rho_w) = 2/1001, pair by pair (with
    P_l = 0 every water-light pair has P_ij = rho_l P_w / (rho_l + rho_w))."""
    d, n = 0.02, 8
    H = 2.0 * d
    rho_w, rho_l = 1000.0, 1.0
    x, k, heavy, rest = two_phase_lattice(n, d, rho_w, rho_l)
    V = 1.0 / lattice_sum(CUBIC, d, H)
    rng = np.random.default_rng(3)
    p = np.where(heavy, rng.uniform(0.0, 500.0, len(x)), 0.0)
    c = {"volume": np.full(len(x), V), "pressure": p, "rest_density": rest,
         "kind": np.zeros(len(x), np.int8)}
    start, index = brute_force_neighbors(x, H, 0)
    f = weighted(c, x, H, CUBIC, start, index)
    f0 = np.zeros_like(x)
    pressure_force(CUBIC, H, 0, x, c["volume"], p, start, index, f0)
    light = np.nonzero(~heavy)[0]
    touched = light[np.linalg.norm(f0[light], axis=1) > 0.0]
    assert len(touched) >= n * n  # the first light layer at least
    np.testing.assert_allclose(f[touched], f0[touched] * 2.0 * rho_l / (rho_l + rho_w),
                               rtol=1e-12, atol=1e-15 * np.abs(f0).max())
    # per unit mass: Eq. (6) kicks the light particles ~1000 times harder than the water
    a0 = np.linalg.norm(f0[touched], axis=1).max() / (rho_l * V)
    a = np.linalg.norm(f[touched], axis=1).max() / (rho_l * V)
    assert a0 > 5.0e3 and a < a0 / 500.0  # 8.5e3 and 17 m/s^2


def _scene(tmp_path, materials, bodies, interface=None, alpha=None):
    import tomli_w

    from sphsolid.assemble import assemble
    from sphsolid.scene import load_scene
    from sphsolid.step import build_passes

    pressure = {"eos": "linear"}
    if interface:
        pressure["interface"] = interface
    data = {"simulation": {"end_time": 0.01, "particle_spacing": 0.02},
            "container": {"type": "box", "lower": [0, 0, 0], "upper": [0.2, 0.2, 0.2]},
            "materials": materials, "bodies": bodies, "physics": {"pressure": pressure}}
    if any(m.get("kind") == "solid" for m in materials):
        data["physics"]["elasticity"] = {}
    if alpha is not None:
        data["physics"]["artificial_viscosity"] = {"alpha": alpha}
    p = tmp_path / "s.toml"
    p.write_text(tomli_w.dumps(data), encoding="utf-8")
    scene = load_scene(p)
    return [type(q).__name__ for q in build_passes(scene, assemble(scene, p))]


def _box(name, material, z0, z1):
    return {"name": name, "material": material, "shape": "box", "lower": [0, 0, z0],
            "upper": [0.2, 0.2, z1]}


def test_pressure_pass_is_density_weighted_only_when_asked_and_for_two_fluid_densities(tmp_path):
    water = {"name": "water", "density": 1000.0}
    light = {"name": "light", "density": 1.0}
    solid = {"name": "duck", "kind": "solid", "density": 10.0, "youngs_modulus": 1e5}
    dw = "density_weighted"
    two = [_box("w", "water", 0, 0.1), _box("l", "light", 0.1, 0.2)]
    assert "PressureForceDensityWeighted" in _scene(tmp_path, [water, light], two, dw)
    for iface in (None, "mean"):  # the default is the paper's mean
        names = _scene(tmp_path, [water, light], two, iface)
        assert "PressureForce" in names and "PressureForceDensityWeighted" not in names
    one = [_box("w", "water", 0, 0.1)]
    names = _scene(tmp_path, [water, light], one, dw)  # light is defined but not used
    assert "PressureForce" in names and "PressureForceDensityWeighted" not in names
    names = _scene(tmp_path, [water, solid], [_box("w", "water", 0, 0.1),
                                              _box("d", "duck", 0.1, 0.16)], dw)
    assert "PressureForce" in names and "PressureForceDensityWeighted" not in names


def test_artificial_viscosity_is_fused_with_the_mean_pressure_only(tmp_path):
    """The one-traversal pass replaces pressure + artificial viscosity only for the plain
    Eq. (6) pass; the density-weighted interface keeps its own pressure pass."""
    water = {"name": "water", "density": 1000.0}
    light = {"name": "light", "density": 1.0}
    two = [_box("w", "water", 0, 0.1), _box("l", "light", 0.1, 0.2)]
    names = _scene(tmp_path, [water, light], two, "density_weighted", alpha=0.1)
    assert "PressureForceDensityWeighted" in names and "ArtificialViscosity" in names
    assert "PressureAndArtificialViscosity" not in names
    names = _scene(tmp_path, [water, light], two, "mean", alpha=0.1)
    assert "PressureAndArtificialViscosity" in names
    assert "PressureForce" not in names and "ArtificialViscosity" not in names


# --------------------------------------------------------------------------- artificial viscosity
@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
def test_artificial_viscosity_is_monaghan_s_formula_on_a_pair_and_a_wall(kernel_set):
    """Two particles approaching, then receding, and one approaching a wall particle, against
    Monaghan 1992's F_i = -m_i m_j Pi_ij grad_i W_ij with Pi_ij = -nu min(v_ij . x_ij, 0) /
    (r^2 + 0.01 h^2), nu = 2 alpha h c / (rho_i + rho_j), h = H / 2, written out here with
    the kernel's gradient (a wrong sign, H for h, a lost regulariser or a force on receding
    pairs fails it); a wall weighs rho0_i V_b at rest with rho0_i. The force slows the
    approach (it dissipates)."""
    ks = KERNEL_SETS[kernel_set]
    H, alpha, c = 0.04, 0.3, 20.0
    h = 0.5 * H
    x = np.array([[0.0, 0.0, 0.0], [0.015, 0.004, -0.003]])
    mass = np.array([1.1e-3, 0.9e-3])
    density = np.array([1010.0, 990.0])
    rest = np.array([1000.0, 1000.0])
    volume = mass / density
    start = np.array([0, 2, 4])
    index = np.array([0, 1, 1, 0], dtype=np.int64)

    def reference(v, i, j, mj, rhoj):
        xij = x[i] - x[j]
        vij = v[i] - (v[j] if v is not None else 0.0)
        r = float(np.linalg.norm(xij))
        grad = dw(ks.gradient, r, H) / r * xij  # grad_i W_ij
        vx = float(vij @ xij)
        nu = 2.0 * alpha * h * c / (density[i] + rhoj)
        pi_ij = -nu * min(vx, 0.0) / (r * r + 0.01 * h * h)
        return -mass[i] * mj * pi_ij * grad

    for sign in (1.0, -1.0):  # approaching, then receding
        v = np.array([[0.5, 0.1, 0.0], [-0.3, 0.0, 0.2]]) * sign
        f = np.zeros_like(x)
        artificial_viscosity_force(ks.gradient, H, alpha, c, 0, x, v, mass, density, rest,
                                   volume, start, index, f)
        expected = np.array([reference(v, 0, 1, mass[1], density[1]),
                             reference(v, 1, 0, mass[0], density[0])])
        np.testing.assert_allclose(f, expected, rtol=1e-12, atol=1e-30)
        if sign > 0:
            assert np.abs(f).max() > 0.0
            assert float(np.sum(f * v)) < 0.0  # power < 0: it dissipates
        else:
            assert np.all(f == 0.0)  # receding: no force

    # particle 0 a wall (nb = 1): at rest whatever its stored velocity, mass rho0_i V_b,
    # density rho0_i
    v = np.array([[0.7, -0.2, 0.1], [-0.4, 0.1, 0.05]])
    vb = 1.3e-6
    vol = volume.copy()
    vol[0] = vb
    f = np.zeros_like(x)
    artificial_viscosity_force(ks.gradient, H, alpha, c, 1, x, v, mass, density, rest, vol,
                               start[1:] - 2, index[2:], f)
    v_wall = v.copy()
    v_wall[0] = 0.0
    exp = reference(v_wall, 1, 0, rest[1] * vb, rest[1])
    np.testing.assert_allclose(f[1], exp, rtol=1e-12)
    assert np.all(f[0] == 0.0)  # walls get no force
    assert float(f[1] @ v[1]) < 0.0
