"""Unit tests of the elastic model (physics/elasticity_paper.py, paper Eq. (4)):
rest state and rigid motions give no force, a 1% stretch gives Hooke's stress, internal
forces conserve momentum, and the force is minus the gradient of the elastic energy."""
from __future__ import annotations

import numpy as np
import pytest

from sphsolid.kernels import CUBIC, lattice_sum
from sphsolid.physics.elasticity_paper import (RestConfiguration, deformation_gradient,
                                               elastic_energy, elastic_force, lame, stvk_stress)

D = 0.01
H = 2.0 * D


def block(n=(7, 6, 5), correct=True):
    g = [np.arange(k) * D for k in n]
    X = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)
    V0 = np.full(len(X), 1.0 / lattice_sum(CUBIC, D, H))
    rest = RestConfiguration(np.arange(len(X)), np.zeros(len(X), int), X, V0, CUBIC, H, correct)
    return rest, X


def forces(rest, x, E=1e6, nu=0.3):
    lam, mu = lame(E, nu)
    n = len(rest.particles)
    lam_a, mu_a = np.full(n, lam), np.full(n, mu)
    F = np.zeros((n, 3, 3))
    P = np.zeros((n, 3, 3))
    psi = np.zeros(n)
    deformation_gradient(x, rest.particles, rest.V0, rest.start, rest.index, rest.G, rest.L, F)
    stvk_stress(F, rest.Q, lam_a, mu_a, P, psi)
    f = np.zeros_like(x)
    elastic_force(rest.particles, rest.V0, rest.start, rest.index, rest.G, rest.L, P, f)
    return f, F, P, lam_a, mu_a


def strain_force_scale(rest, X):
    """Largest force under a 1% uniaxial stretch: the yardstick for 'zero'."""
    x = X * np.array([1.01, 1.0, 1.0])
    f, *_ = forces(rest, x)
    return np.abs(f).max()


def rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_rest_state_and_rigid_motions_give_no_force():
    rest, X = block()
    scale = strain_force_scale(rest, X)
    for x in (X.copy(), X + np.array([0.3, -0.2, 1.7]),
              X @ rotation([1, 2, 3], np.pi / 2).T + 0.1,
              X @ rotation([0, 0, 1], 2.0).T):
        f, F, *_ = forces(rest, x)
        assert np.abs(f).max() / scale < 1e-8
    # the deformation gradient of a rotation is the rotation, at the surface too
    R = rotation([1, 2, 3], np.pi / 2)
    _, F, *_ = forces(rest, X @ R.T)
    assert np.allclose(F, R, atol=1e-10)


def test_without_correction_a_rotation_makes_surface_forces():
    """Why the kernel-gradient correction is on by default: without it the sum deficiency
    at the surface turns a rigid rotation into forces of the order of a strain's."""
    rest, X = block(correct=False)
    scale = strain_force_scale(rest, X)
    f, *_ = forces(rest, X @ rotation([1, 2, 3], np.pi / 2).T)
    assert np.abs(f).max() / scale > 1e-2


def test_uniform_stretch_gives_hookean_stress_in_the_interior():
    """1% stretch along x with nu = 0: the first Piola stress of St. Venant-Kirchhoff,
    P_xx = F_xx S_xx = 1.01 * E (1.01^2 - 1) / 2 = 1.01505 E * 0.01, to round-off (the
    corrected gradient is exact for an affine motion, so every particle has it, the surface
    included); the second Piola stress (1.005) or a linear strain (1.000) would fail it.
    Interior particles feel no net force."""
    rest, X = block((9, 9, 9))
    E = 1e6
    x = X * np.array([1.01, 1.0, 1.0])
    f, F, P, *_ = forces(rest, x, E=E, nu=0.0)
    interior = np.all((X > 2.5 * D) & (X < X.max(axis=0) - 2.5 * D), axis=1)
    assert interior.sum() > 0
    expected = 1.01 * E * (1.01 ** 2 - 1.0) / 2.0
    assert np.allclose(P[:, 0, 0], expected, rtol=1e-10)
    assert np.abs(P[:, 1, 1]).max() < 1e-10 * expected  # nu = 0: no lateral stress
    assert np.abs(f[interior]).max() < 1e-8 * np.abs(f).max()
    # surface particles are pulled back: the +x face feels a force toward -x
    face = X[:, 0] > X[:, 0].max() - 0.5 * D
    assert np.all(f[face, 0] < 0)


def test_internal_forces_conserve_momentum():
    rng = np.random.default_rng(3)
    rest, X = block()
    x = X + rng.normal(scale=0.05 * D, size=X.shape)
    f, *_ = forces(rest, x)
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * np.abs(f).sum()
    # and angular momentum: the force is minus the gradient of an energy that a rotation
    # leaves unchanged, so its torque about any point vanishes (checked here directly, not
    # only through the energy-gradient test)
    for correct in (True, False):
        r, _ = block(correct=correct)
        f, *_ = forces(r, x)
        arm = x - x.mean(axis=0) + np.array([0.3, -0.2, 0.1])
        torque = np.cross(arm, f).sum(axis=0)
        assert np.abs(torque).max() < 1e-12 * (np.linalg.norm(arm, axis=1)
                                               * np.linalg.norm(f, axis=1)).sum()


@pytest.mark.parametrize("correct", [True, False])
def test_force_is_minus_the_energy_gradient(correct):
    rng = np.random.default_rng(7)
    rest, X = block((5, 4, 4), correct)
    x = X @ rotation([0.3, 1, 0.2], 0.4).T + rng.normal(scale=0.03 * D, size=X.shape)
    E, nu = 1e6, 0.3
    f, _, _, lam, mu = forces(rest, x, E, nu)
    eps = 1e-7 * D
    for k in rng.choice(len(X), 6, replace=False):
        for a in range(3):
            xp, xm = x.copy(), x.copy()
            xp[k, a] += eps
            xm[k, a] -= eps
            fd = -(elastic_energy(rest, xp, lam, mu) - elastic_energy(rest, xm, lam, mu)) / (2 * eps)
            assert fd == pytest.approx(f[k, a], rel=1e-5, abs=1e-6 * np.abs(f).max())


def test_one_particle_thick_sheet_is_at_rest_and_rigid_motions_cost_nothing():
    """A sheet one particle thick has a singular correction matrix. With the pseudo-inverse
    alone F = I - n n^T at rest, E_nn = -1/2 and the sheet started with elastic energy
    (4.3 J in tests/physics/test_hard_cases.py's sheet; it flew apart). With the strain projected
    on the sheet's plane (``RestConfiguration.Q``): zero energy at rest and under rigid
    motions, in-plane Hooke's stress under a 1% stretch, and still the exact energy
    gradient."""
    rest, X = block(n=(8, 7, 1))
    assert np.allclose(rest.Q[0], np.diag([1.0, 1.0, 0.0]), atol=1e-9)
    E, nu = 1e6, 0.0
    lam, mu = lame(E, nu)
    lam_a, mu_a = np.full(len(X), lam), np.full(len(X), mu)
    assert elastic_energy(rest, X, lam_a, mu_a) == pytest.approx(0.0, abs=1e-20)
    scale = strain_force_scale(rest, X)
    for x in (X + 0.2, X @ rotation([0, 0, 1], 0.7).T, X @ rotation([1, 2, 3], 1.1).T):
        f, *_ = forces(rest, x)
        assert np.abs(f).max() / scale < 1e-8
        assert elastic_energy(rest, x, lam_a, mu_a) < 1e-18
    # 1% in-plane stretch, nu = 0: P_xx = E * 0.01 (1 + 0.01/2) (1.01) in the sheet's middle,
    # exact (the projected, corrected gradient is exact for an in-plane affine motion)
    x = X * np.array([1.01, 1.0, 1.0])
    f, F, P, *_ = forces(rest, x, E=E, nu=nu)
    mid = np.argmin(np.sum((X - X.mean(axis=0)) ** 2, axis=1))
    assert P[mid, 0, 0] == pytest.approx(E * 0.01 * 1.005 * 1.01, rel=1e-10)
    # energy gradient by central differences at a random deformation
    rng = np.random.default_rng(5)
    x = X + rng.normal(scale=1e-4, size=X.shape)
    f, *_ = forces(rest, x, E=E, nu=nu)
    k, a, h = 17, 1, 1e-8
    xp, xm = x.copy(), x.copy()
    xp[k, a] += h
    xm[k, a] -= h
    fd = -(elastic_energy(rest, xp, lam_a, mu_a) - elastic_energy(rest, xm, lam_a, mu_a)) / (2 * h)
    assert f[k, a] == pytest.approx(fd, rel=1e-4, abs=1e-6 * np.abs(f).max())


def test_a_compressed_solid_resists_through_its_elastic_bulk_modulus_and_the_eos():
    """Virial of a uniformly scaled block (sum_i x_i . f_i = 3 p V for a uniform pressure
    p): the elastic forces alone give p = K dv, K = E / (3 (1 - 2 nu)), within 2% in
    compression and in tension (measured 0.9925 and 1.0075; St. Venant-Kirchhoff is
    nonlinear at that order). The EOS pressure, which also acts between solid particles
    (the deviation in ``elasticity_paper``'s docstring), adds in compression between 0.4
    and 1 times rho0 c^2 dv (measured 0.589: the outer layers' kernel deficit keeps them
    below rest density, so unpressurised) and nothing in tension (clamped at 0). With
    duck_stream's duck (rho0 = 5000 kg/m^3, c = 38 m/s, E = 5e5 Pa, nu = 0.3) the EOS
    part is 10 times the elastic one."""
    from sphsolid.neighbors import brute_force_neighbors
    from sphsolid.physics.density import NUMBER_DENSITY, compute_density
    from sphsolid.physics.pressure_wcsph import EOS_MODELS, equation_of_state, pressure_force

    rest, X = block((11, 11, 11))
    n = len(X)
    rho0, c, E, nu = 5000.0, 38.0, 5.0e5, 0.3
    K = E / (3.0 * (1.0 - 2.0 * nu))
    delta0 = lattice_sum(CUBIC, D, H)
    mass, r0 = np.full(n, rho0 / delta0), np.full(n, rho0)
    centre = X.mean(axis=0)
    for s in (0.995, 1.005):
        x = centre + (X - centre) * s
        dv = s ** -3 - 1.0  # relative density change
        volume = n * (s * D) ** 3
        fe, *_ = forces(rest, x, E=E, nu=nu)
        p_elastic = np.sum((x - centre) * fe) / (3.0 * volume)
        assert p_elastic == pytest.approx(K * dv, rel=0.02)
        start, index = brute_force_neighbors(x, H, 0)
        rho, vol, p = np.zeros(n), np.full(n, 1.0 / delta0), np.zeros(n)
        compute_density(NUMBER_DENSITY, CUBIC, H, 0, x, mass, r0, vol, start, index, rho)
        equation_of_state(EOS_MODELS["linear"], c * c, 7.0, True, 0, rho, r0, p)
        fp = np.zeros_like(x)
        pressure_force(CUBIC, H, 0, x, vol, p, start, index, fp)
        p_eos = np.sum((x - centre) * fp) / (3.0 * volume)
        if s < 1.0:
            assert 0.4 * rho0 * c * c * dv < p_eos < rho0 * c * c * dv
            assert p_eos > 5.0 * p_elastic
        else:
            assert np.all(fp == 0.0)

