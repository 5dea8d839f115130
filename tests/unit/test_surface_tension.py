"""Surface tension, unit level: the paper's model (Eqs. 9-12) and Müller 2003 (Eq. 8).

Particles are placed by hand (lattices, spheres, slabs, sparse clusters) and the compiled
kernels are called directly with brute-force neighbour lists, so each test isolates one
formula. Tolerances are stated where they are used. The relaxed-sphere curvature and the
drop validations (Young-Laplace, Rayleigh, parasitic currents) are in
``test_validation_surface_tension.py``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sphsolid.kernels import CUBIC, grad_factor, lattice_sum
from sphsolid.neighbors import brute_force_neighbors
from sphsolid.physics.density import NUMBER_DENSITY, compute_density
from sphsolid.physics.surface_tension_mueller2003 import mueller_force
from sphsolid.physics.surface_tension_paper import (colour_gradient, colour_volume,
                                                    curvature_force, difference_form_gradient,
                                                    reproducing_divergence)

D = 0.001
SIGMA = 0.0728


class Cloud:
    """Particles with number-density (Eq. 5) densities and the paper model's fields."""

    def __init__(self, x, phase=None, rho0=(1000.0,), ratio=2.5, threshold=0.3,
                 sigma_air=None, sigma_pair=None, cap_volume=True):
        self.x = np.ascontiguousarray(x, dtype=np.float64)
        n = len(self.x)
        self.H = ratio * D
        self.h = 0.5 * self.H
        self.phase = np.zeros(n, np.int32) if phase is None else np.asarray(phase, np.int32)
        rho0 = np.asarray(rho0, float)
        self.rest = rho0[self.phase]
        delta0 = lattice_sum(CUBIC, D, self.H)
        self.mass = self.rest / delta0
        self.start, self.index = brute_force_neighbors(self.x, self.H, 0)
        self.density = np.empty(n)
        self.volume = np.empty(n)
        compute_density(NUMBER_DENSITY, CUBIC, self.H, 0, self.x, self.mass, self.rest,
                        self.volume, self.start, self.index, self.density)
        self.vol = np.empty(n)
        if cap_volume:
            colour_volume(0, self.volume, self.mass, self.rest, self.vol)
        else:
            self.vol[:] = self.volume
        k = len(rho0)
        self.sigma_air = np.full(k, SIGMA) if sigma_air is None else np.asarray(sigma_air, float)
        self.sigma_pair = np.zeros((k, k)) if sigma_pair is None else np.asarray(sigma_pair, float)
        self.grad_c = np.zeros((n, 3))
        self.sdir = np.zeros((n, 3))
        self.normal = np.zeros((n, 3))
        self.reliable = np.zeros(n, np.int8)
        self.weight = np.zeros(n)
        self.delta = np.zeros(n)
        self.area_norm = np.zeros(n)
        self.kappa = np.zeros(n)
        self.force = np.zeros((n, 3))
        colour_gradient(CUBIC, self.H, self.h, threshold, 0, self.x, self.vol, self.density,
                        self.phase, self.sigma_air, self.sigma_pair, self.start, self.index,
                        self.grad_c, self.sdir, self.normal, self.reliable, self.weight,
                        self.delta)
        curvature_force(CUBIC, self.H, 0, self.x, self.vol, self.phase, self.normal,
                        self.reliable, self.weight, self.sdir, self.delta, self.start, self.index,
                        self.kappa, self.area_norm, self.force)

    def mueller(self, threshold=0.3):
        n = len(self.x)
        colour = np.zeros(n)
        kappa = np.zeros(n)
        force = np.zeros((n, 3))
        mueller_force(self.H, self.h, threshold, 0, self.x, self.volume, self.phase,
                      self.sigma_air, self.start, self.index, colour, kappa, force)
        return colour, kappa, force


def lattice_box(nx, ny, nz, origin=(0.0, 0.0, 0.0)):
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1)
    return (g.reshape(-1, 3) + 0.5) * D + np.asarray(origin)


def lattice_sphere(R):
    n = int(math.ceil(R / D)) + 1
    p = (np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1)
         .reshape(-1, 3)).astype(float) * D
    return p[np.sum(p * p, axis=1) <= R * R]


# ------------------------------------------------------------------ reproducing divergence
@pytest.mark.parametrize("masked", [False, True])
def test_reproducing_divergence_of_x_is_exactly_three(masked):
    """Eq. (12) with phi = x gives d = 3 to 1e-12 everywhere, surface particles included."""
    x = lattice_sphere(6 * D)
    c = Cloud(x)
    n = len(x)
    mask = np.ones(n, np.int8)
    if masked:  # any subset of pairs: numerator and denominator are the same sum
        mask = (np.random.default_rng(1).random(n) < 0.6).astype(np.int8)
    out = np.zeros(n)
    reproducing_divergence(CUBIC, c.H, 0, x, c.vol, c.phase, x.copy(), mask, c.start, c.index,
                           out)
    r = np.linalg.norm(x, axis=1)
    defined = mask == 1
    assert np.max(np.abs(out[defined] - 3.0)) < 1e-12
    assert np.any(defined & (r > 5 * D))  # the outer layer is among them


def test_plain_divergence_is_biased_at_the_surface():
    """What the reproducing normalisation buys: the plain SPH divergence of x,
    ``-sum_j V_j x_ij . grad_i W_ij``, is 3 inside but far below 3 in the outer layer."""
    x = lattice_sphere(6 * D)
    c = Cloud(x)
    plain = np.zeros(len(x))
    for i in range(len(x)):
        for j in c.index[c.start[i]:c.start[i + 1]]:
            e = x[i] - x[j]
            plain[i] -= c.vol[j] * grad_factor(CUBIC, float(np.linalg.norm(e)), c.H) * (e @ e)
    r = np.linalg.norm(x, axis=1)
    assert abs(np.mean(plain[r < 2 * D]) - 3.0) < 0.1
    assert np.mean(plain[r > 5 * D]) < 2.0


# ------------------------------------------------------------------ colour gradient, normals
def test_flat_free_surface_normal_within_two_degrees():
    """A slab with a free top: the reliable particles' normals are within 2° of +z (and
    the sides' of their own faces); the interior has no normal."""
    x = lattice_box(12, 12, 8)
    c = Cloud(x)
    top = (x[:, 2] > 7 * D) & (np.abs(x[:, 0] - 6 * D) < 3 * D) & (np.abs(x[:, 1] - 6 * D) < 3 * D)
    assert np.all(c.reliable[top] == 1)
    ang = np.degrees(np.arccos(np.clip(c.normal[top, 2], -1.0, 1.0)))
    assert ang.max() < 2.0
    inner = np.all((x > 3 * D) & (x < np.array([9, 9, 5]) * D), axis=1)
    assert np.all(c.reliable[inner] == 0)


def test_jittered_flat_surface_normal_within_two_degrees_on_average():
    """Lattice jittered by 5% of d: the jitter makes the surface itself bumpy by a few
    degrees (measured mean deviation 3.8°, max < 10°), but the layer's mean normal, the
    normal of the flat interface it samples, is within 2° of +z."""
    x = lattice_box(14, 14, 8)
    x += np.random.default_rng(3).normal(scale=0.05 * D, size=x.shape)
    c = Cloud(x)
    top = (x[:, 2] > 7 * D) & (np.abs(x[:, 0] - 7 * D) < 3 * D) & (np.abs(x[:, 1] - 7 * D) < 3 * D)
    ang = np.degrees(np.arccos(np.clip(c.normal[top, 2], -1.0, 1.0)))
    assert ang.max() < 10.0
    mean = c.normal[top].mean(axis=0)
    assert np.degrees(np.arccos(mean[2] / np.linalg.norm(mean))) < 2.0


@pytest.mark.parametrize("ratio", [1.0, 10.0, 100.0])
def test_two_phase_flat_interface(ratio):
    """Water (phase 0) under a light fluid (phase 1, rho0 = 1000/ratio), filling the box:
    normals at the interface within 2° of +z on the water side and -z on the light side,
    and the delta function is split by density as Eq. (10) says: the water side carries
    rho_w/(rho_w+rho_l) of it (10/11 at 1:10)."""
    x = lattice_box(12, 12, 12)
    phase = (x[:, 2] > 6 * D).astype(np.int32)
    c = Cloud(x, phase=phase, rho0=(1000.0, 1000.0 / ratio), sigma_air=(0.0, 0.0),
              sigma_pair=[[0.0, SIGMA], [SIGMA, 0.0]])
    mid = (np.abs(x[:, 0] - 6 * D) < 3 * D) & (np.abs(x[:, 1] - 6 * D) < 3 * D)
    w = mid & (phase == 0) & (x[:, 2] > 5 * D)
    li = mid & (phase == 1) & (x[:, 2] < 7 * D)
    assert np.all(c.reliable[w] == 1) and np.all(c.reliable[li] == 1)
    assert np.degrees(np.arccos(np.clip(c.normal[w, 2], -1, 1))).max() < 2.0
    assert np.degrees(np.arccos(np.clip(-c.normal[li, 2], -1, 1))).max() < 2.0
    col = mid & (np.abs(x[:, 2] - 6 * D) < 3 * D)
    gw = np.sum(np.linalg.norm(c.grad_c[col & (phase == 0)], axis=1) * c.vol[col & (phase == 0)])
    gl = np.sum(np.linalg.norm(c.grad_c[col & (phase == 1)], axis=1) * c.vol[col & (phase == 1)])
    expected = ratio / (ratio + 1.0)
    assert gw / (gw + gl) == pytest.approx(expected, abs=0.03)


def test_printed_eq10_vanishes_at_a_free_surface():
    """Why sphsolid uses the own-phase colour: Eq. (9)-(10) as printed (colour 1 only on
    *other* phases) is identically 0 on a free surface with no air particles, so it would
    give water no surface tension at all; the own-phase form is about 1/h there."""
    x = lattice_box(10, 10, 6)
    c = Cloud(x)
    out = np.ones((len(x), 3))
    difference_form_gradient(CUBIC, c.H, 0, x, c.vol, c.density, c.phase, c.start, c.index,
                             out)
    assert np.all(out == 0.0)
    top = x[:, 2] > 5 * D
    assert np.min(np.linalg.norm(c.grad_c[top], axis=1) * c.h) > 0.5


def test_printed_eq10_is_minus_our_interface_part_between_two_phases():
    """Between two phases filling the box the printed form and ours agree up to sign
    (ours points into i's own phase) away from the free boundary of the box."""
    x = lattice_box(10, 10, 10)
    phase = (x[:, 2] > 5 * D).astype(np.int32)
    c = Cloud(x, phase=phase, rho0=(1000.0, 100.0), sigma_air=(0.0, 0.0),
              sigma_pair=[[0.0, SIGMA], [SIGMA, 0.0]])
    out = np.zeros((len(x), 3))
    difference_form_gradient(CUBIC, c.H, 0, x, c.vol, c.density, c.phase, c.start, c.index,
                             out)
    inner = np.all((x > 3 * D) & (x < 7 * D), axis=1)
    # sum_j (V_i^2+V_j^2) grad W = 0 in a full lattice neighbourhood, so the two differ by
    # exactly that vanishing sum
    np.testing.assert_allclose(c.grad_c[inner], -out[inner], atol=1e-9 * np.abs(out).max())


def test_rest_volume_cap_keeps_normals_outward():
    """The deviation in ``colour_volume``: with V = m/rho the outer layers' inflated
    volumes make the colour overshoot inside and the second and third layers' normals
    point inward; with the cap at m/rho0 every reliable normal points outward."""
    R = 10 * D
    x = lattice_sphere(R)
    rhat = x / np.maximum(np.linalg.norm(x, axis=1), 1e-30)[:, None]
    raw = Cloud(x, cap_volume=False, threshold=0.05)
    cap = Cloud(x, cap_volume=True, threshold=0.05)
    r = np.linalg.norm(x, axis=1)
    band = (r > R - 3 * D) & (r < R - 1 * D)
    cos_raw = np.sum(raw.normal * rhat, axis=1)[band & (raw.reliable == 1)]
    cos_cap = np.sum(cap.normal * rhat, axis=1)[band & (cap.reliable == 1)]
    assert np.mean(cos_raw < 0.0) > 0.3          # measured 0.5: a third or more inward
    assert np.mean(cos_cap < 0.0) < 0.02         # measured 0


# ------------------------------------------------------------------ curvature
def test_tangential_curvature_on_a_one_layer_shell():
    """Why the curvature inverts Eq. (11)'s matrix in the tangent plane: on a shell of
    reliable particles one layer thick (a free surface seen through its normals) Eq. (12)'s
    isotropic d = 3 overestimates kappa of exact radial normals by about 3/2; the
    tangent-plane form is within 10% of 2/R."""
    R = 10 * D
    x = lattice_sphere(R)
    c = Cloud(x)
    r = np.linalg.norm(x, axis=1)
    shell = (r > R - 1.0 * D).astype(np.int8)
    exact = np.where(shell[:, None] == 1, x / np.maximum(r, 1e-30)[:, None], 0.0)
    eq12 = np.zeros(len(x))
    reproducing_divergence(CUBIC, c.H, 0, x, c.vol, c.phase, exact, shell, c.start, c.index,
                           eq12)
    ours = np.zeros(len(x))
    curvature_force(CUBIC, c.H, 0, x, c.vol, c.phase, exact, shell, shell.astype(float),
                    np.zeros((len(x), 3)), np.zeros(len(x)), c.start, c.index, ours,
                    np.zeros(len(x)), np.zeros((len(x), 3)))
    s = shell == 1
    k_eq12 = np.mean(eq12[s] * r[s] / 2)
    k_ours = np.mean(ours[s] * r[s] / 2)
    assert k_eq12 > 1.3
    assert abs(k_ours - 1.0) < 0.10


@pytest.mark.parametrize("Rd", [6, 10])
def test_lattice_sphere_curvature_paper_vs_mueller(Rd):
    """Lattice spheres (the worst case: a staircase surface). Measured ratios of the mean
    kappa_i r_i / 2 over particles with a normal (1 = exact) at H = 2.5 d:
    paper model 1.07 (R/d 6) / 1.10 (R/d 10); Müller 2003 2.9 / 4.5. The paper
    model must be within 25% and at least twice as close to exact as Müller's."""
    R = Rd * D
    x = lattice_sphere(R)
    c = Cloud(x)
    r = np.linalg.norm(x, axis=1)
    s = c.reliable == 1
    paper = np.mean(c.kappa[s] * r[s] / 2)
    _, km, _ = c.mueller()
    sm = km != 0
    mueller = np.mean(km[sm] * r[sm] / 2)
    print(f"lattice sphere R/d={Rd}: paper {paper:.3f}, mueller {mueller:.3f}")
    assert abs(paper - 1.0) < 0.25
    assert abs(mueller - 1.0) > 2 * abs(paper - 1.0)


def test_drop_is_pushed_inward():
    """Sign: on a sphere every surface force points inward (F . r < 0) in both models."""
    x = lattice_sphere(8 * D)
    c = Cloud(x)
    r = np.linalg.norm(x, axis=1)
    outer = r > 7 * D
    radial = np.sum(c.force * x, axis=1)[outer]
    assert np.mean(radial < 0) > 0.95 and np.sum(radial) < 0
    _, _, fm = c.mueller()
    assert np.sum(np.sum(fm * x, axis=1)[outer]) < 0


# ------------------------------------------------------------------ sparse neighbourhoods
SPARSE = {
    "isolated": np.array([[0.0, 0.0, 0.0]]),
    "pair": np.array([[0.0, 0.0, 0.0], [0.9 * D, 0.0, 0.0]]),
    "pair_at_support_edge": np.array([[0.0, 0.0, 0.0], [2.4999 * D, 0.0, 0.0]]),
    "three": np.array([[0.0, 0.0, 0.0], [D, 0.0, 0.0], [0.5 * D, 0.8 * D, 0.0]]),
    "coincident": np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [D, 0.0, 0.0]]),
    "coincident_only": np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
}


@pytest.mark.parametrize("case", sorted(SPARSE))
def test_sparse_neighbourhoods_give_finite_forces(case):
    """Isolated particles, a single pair, a three-particle droplet and coincident particles:
    every field finite, both models. Forces stay below sigma * 10 d (a generous bound: the
    pull a 2-d droplet can exert is ~sigma * 2 pi r)."""
    x = SPARSE[case]
    c = Cloud(x)
    for a in (c.grad_c, c.normal, c.kappa, c.force):
        assert np.all(np.isfinite(a))
    _, km, fm = c.mueller()
    assert np.all(np.isfinite(km)) and np.all(np.isfinite(fm))
    bound = SIGMA * 10 * D
    assert np.max(np.linalg.norm(c.force, axis=1)) < bound
    assert np.max(np.linalg.norm(fm, axis=1)) < bound
    if case == "isolated":
        assert np.all(c.force == 0.0) and np.all(fm == 0.0)


def test_sigma_zero_material_feels_only_its_pairs():
    """Coefficients: a solid with sigma_air = 0 next to water, pair coefficient 0, gets no
    surface force; the water's free surface still does."""
    x = lattice_box(10, 10, 10)
    phase = (x[:, 2] > 5 * D).astype(np.int32)
    c = Cloud(x, phase=phase, rho0=(1000.0, 5000.0), sigma_air=(SIGMA, 0.0),
              sigma_pair=np.zeros((2, 2)))
    assert np.all(c.force[phase == 1] == 0.0)
    assert np.any(c.force[phase == 0] != 0.0)


def _spheroid_area(a, b):
    """Surface area of the spheroid with polar semi-axis a and equatorial b."""
    if a > b:
        e = math.sqrt(1 - b * b / (a * a))
        return 2 * math.pi * b * b * (1 + a / (b * e) * math.asin(e))
    e = math.sqrt(1 - a * a / (b * b))
    return 2 * math.pi * b * b * (1 + a * a / (b * b * e) * math.atanh(e))


@pytest.mark.parametrize("s", [-0.2, -0.1, 0.1, 0.2])
def test_l2_restoring_force_matches_surface_energy(s):
    """The force behind the drop's l = 2 oscillation. A lattice spheroid of volume-keeping
    stretch s (semi-axes R(1+s), R/sqrt(1+s)) must feel the generalised force
    ``sum_i F_i . dx_i/ds = -sigma dA/ds`` (the surface energy's slope). Measured at
    R/d = 10, s = -0.2 / -0.1 / +0.1 / +0.2: paper model +11.2% / +17.8% / +3.3% / -2.9%
    (this helper's pipeline: raw normals and curvature; as shipped, with both averaged,
    +8.5% / +12.5% / -5.9% / -2.7%); Müller 2003 -76% / -57% / -40% / -18%."""
    R = 10 * D
    n = int(R * 1.5 / D) + 2
    g = np.stack(np.meshgrid(*[np.arange(-n, n + 1)] * 3, indexing="ij"), -1)
    g = g.reshape(-1, 3).astype(float) * D
    a, b = R * (1 + s), R / math.sqrt(1 + s)
    x = g[(g[:, 0] / a) ** 2 + (g[:, 1] / b) ** 2 + (g[:, 2] / b) ** 2 <= 1]
    eps = 1e-6
    dA = (_spheroid_area(R * (1 + s + eps), R / math.sqrt(1 + s + eps))
          - _spheroid_area(R * (1 + s - eps), R / math.sqrt(1 + s - eps))) / (2 * eps)
    exact = -SIGMA * dA
    mode = np.c_[x[:, 0], -0.5 * x[:, 1], -0.5 * x[:, 2]] / (1 + s)
    c = Cloud(x)
    paper = np.sum(c.force * mode)
    _, _, fm = c.mueller()
    mueller = np.sum(fm * mode)
    shipped = np.sum(shipped_force(c)[0] * mode)
    print(f"s={s:+.1f}: -sigma dA/ds {exact:+.3e}, paper {paper / exact - 1:+.1%}, "
          f"shipped {shipped / exact - 1:+.1%}, mueller {mueller / exact - 1:+.1%}")
    assert abs(paper / exact - 1) < 0.20
    # the pass as shipped (both averages on): its magnitude is held here too, not only by
    # the slow suite's Young-Laplace and Rayleigh tests
    assert abs(shipped / exact - 1) < 0.20
    assert abs(paper / exact - 1) <= abs(mueller / exact - 1) + 0.05


def test_curvature_smoothing_cuts_the_scatter_and_keeps_the_mean():
    """Why ``curvature_smoothing`` is on: on a sphere jittered by 5% of d (R/d = 10) the
    pointwise kappa scatters; the Shepard average over neighbours with a normal cuts its
    interquartile range from 0.80 to 0.43 (x 2/R) and leaves the mean unchanged
    (1.237 / 1.238)."""
    from sphsolid.kernels import CUBIC as VALUE_KERNEL
    from sphsolid.physics.surface_tension_paper import smoothed_curvature_force

    R = 10 * D
    x = lattice_sphere(R)
    x = x + np.random.default_rng(7).normal(scale=0.05 * D, size=x.shape)
    c = Cloud(x)
    s = c.reliable == 1
    smooth = np.zeros(len(x))
    smoothed_curvature_force(VALUE_KERNEL, c.H, 0, x, c.vol, c.phase, c.reliable, c.weight,
                             c.kappa, c.normal, c.sdir, c.area_norm, c.start, c.index, smooth,
                             np.zeros((len(x), 3)))
    def iqr(a):
        q75, q25 = np.percentile(a, [75, 25])
        return q75 - q25

    raw, smoothed = iqr(c.kappa[s]), iqr(smooth[s])
    print(f"kappa interquartile range raw {raw * R / 2:.3f}, smoothed {smoothed * R / 2:.3f} "
          f"(x 2/R); means {np.mean(c.kappa[s]) * R / 2:.3f} / {np.mean(smooth[s]) * R / 2:.3f}")
    assert smoothed < 0.65 * raw
    assert np.mean(smooth[s]) == pytest.approx(np.mean(c.kappa[s]), rel=0.05)


# ------------------------------------------------------------------ step 4's deviations
def shipped_force(c):
    """The force of the pass as shipped (``normal_smoothing`` and ``curvature_smoothing``
    on) on a Cloud's particles: (force, averaged normals, curvature)."""
    from sphsolid.physics.surface_tension_paper import (smoothed_curvature_force,
                                                        smoothed_normals)
    n = len(c.x)
    ns, raw, lam, kappa = np.zeros((n, 3)), np.zeros(n), np.zeros(n), np.zeros(n)
    force = np.zeros((n, 3))
    smoothed_normals(CUBIC, c.H, 0, c.x, c.vol, c.phase, c.reliable, c.weight, c.normal,
                     c.start, c.index, ns)
    curvature_force(CUBIC, c.H, 0, c.x, c.vol, c.phase, ns, c.reliable, c.weight, c.sdir,
                    c.delta, c.start, c.index, raw, lam, force, False)
    smoothed_curvature_force(CUBIC, c.H, 0, c.x, c.vol, c.phase, c.reliable, c.weight, raw, ns,
                             c.sdir, lam, c.start, c.index, kappa, force)
    return force, ns, kappa


def _spread_top_layer(stretch):
    """A 24 x 20 x 8 slab whose top layer is stretched along x by ``stretch`` about the
    centre (particles per area / stretch); the rest stays a lattice."""
    x = lattice_box(24, 20, 8)
    top = x[:, 2] > 7 * D
    layer = x[top].copy()
    layer[:, 0] = 12 * D + stretch * (layer[:, 0] - 12 * D)
    layer = layer[(layer[:, 0] > 0) & (layer[:, 0] < 24 * D)]
    return np.vstack([x[~top], layer])


@pytest.mark.parametrize("stretch", [0.8, 1.0, 1.25])
def test_area_normalisation_counts_area_not_particles(stretch):
    """Step 4's Lambda: under a smooth window w on a slab's top, sum_i w_i D_i / Lambda_i
    over the reliable particles is the window's area (int w dA) within 3% whether the top
    layer is a lattice layer, bunched to 0.8 d or spread to 1.25 d along x, while the
    paper's shares sum_i w_i D_i follow the packing. Measured: area ratio
    0.999 / 1.001 / 0.998 (stretch 0.8 / 1 / 1.25), paper's D 1.112 / 0.921 / 0.744."""
    x = _spread_top_layer(stretch)
    c = Cloud(x)
    s = (c.reliable == 1) & (x[:, 2] > 4 * D)  # the top, not the bottom
    r2 = (x[:, 0] - 12 * D) ** 2 + (x[:, 1] - 10 * D) ** 2
    win = np.exp(-r2 / (2 * (2 * D) ** 2))
    area = 2 * math.pi * (2 * D) ** 2
    a = np.sum((win * c.delta / np.maximum(c.area_norm, 1e-300))[s]) / area
    dsum = np.sum((win * c.delta)[s]) / area
    print(f"stretch {stretch}: area ratio {a:.3f}, paper's D ratio {dsum:.3f}")
    assert abs(a - 1.0) < 0.03
    if stretch != 1.0:
        assert abs(dsum - 0.921) > 0.08


def _jittered_sphere(jitter, seed=7):
    R = 10 * D
    x = lattice_sphere(R)
    return x + np.random.default_rng(seed).normal(scale=jitter * D, size=x.shape)


def test_normal_smoothing_keeps_a_rough_sphere_round():
    """Why ``normal_smoothing``: a lattice sphere (R/d = 10) jittered by 10% of d is rough at
    the particle scale, and the divergence of its raw normals reads that as extra curvature
    (mean kappa / (2/R) measured 1.55); with the Shepard-averaged normals it is 0.91, and
    the scatter (standard deviation) falls from 4.6 to 2.9 x 2/R."""
    R = 10 * D
    c = Cloud(_jittered_sphere(0.10))
    _, _, kappa = shipped_force(c)
    s = c.reliable == 1
    raw, smooth = np.mean(c.kappa[s]) * R / 2, np.mean(kappa[s]) * R / 2
    print(f"mean kappa/(2/R): raw normals {raw:.3f}, averaged normals {smooth:.3f}; sd "
          f"{np.std(c.kappa[s]) * R / 2:.3f} / {np.std(kappa[s]) * R / 2:.3f}")
    assert abs(smooth - 1.0) < 0.25
    assert abs(raw - 1.0) > abs(smooth - 1.0) + 0.1


def test_force_is_along_the_normal():
    """Step 4 keeps only the normal part of S_i: on the jittered sphere the paper's
    V_i kappa_i S_i has a tangential part (measured: 21% of its size on average), which
    pulls outer particles toward denser spots; the shipped force has none."""
    c = Cloud(_jittered_sphere(0.10))
    force, ns, _ = shipped_force(c)
    s = c.reliable == 1
    fn = np.sum(force * ns, axis=1)
    ft = np.linalg.norm(force - fn[:, None] * ns, axis=1)
    assert np.all(ft[s] <= 1e-12 * np.abs(fn[s]).max())
    sd = c.sdir / np.maximum(np.linalg.norm(c.sdir, axis=1), 1e-300)[:, None]
    tilt = np.linalg.norm(sd - np.sum(sd * ns, axis=1)[:, None] * ns, axis=1)[s]
    print(f"paper's S: tangential part {np.mean(tilt):.3f} of |S| on average")
    assert np.mean(tilt) > 0.05
    assert np.sum(fn[s]) < 0  # inward on the whole


def test_force_is_continuous_across_the_normal_threshold():
    """The reliability ramp omega: a lattice sphere's forces with the threshold just below
    and just above one particle's |G_own| h (the particle switches on or off) differ by
    less than 1e-4 of the largest force (Adami's 0/1 flag jumps by that particle's whole
    force and its terms in its neighbours' curvature)."""
    x = lattice_sphere(8 * D)
    base = Cloud(x)
    g = np.linalg.norm(base.grad_c, axis=1) * base.h
    k = int(np.argmin(np.abs(g - 0.45)))  # a particle of the second layer
    lo = Cloud(x, threshold=g[k] * (1 - 1e-7))
    hi = Cloud(x, threshold=g[k] * (1 + 1e-7))
    assert lo.reliable[k] == 1 and hi.reliable[k] == 0
    f_lo, _, _ = shipped_force(lo)
    f_hi, _, _ = shipped_force(hi)
    assert np.abs(f_lo - f_hi).max() < 1e-4 * np.abs(f_lo).max()
