"""Surface tension, both models side by side: validation on a static drop
(docs/validation.md (Young-Laplace pressure)) and on the l = 2 oscillation of a drop
(docs/validation.md (Rayleigh drop oscillation)).

A water drop (sigma = 0.0728 N/m, R = 1 cm) in zero gravity, from ``scenes/droplet.toml``
made spherical, at R/d = 10 and H = 2.5 d. It starts on the lattice, so it first sheds
the staircase's surface energy; a viscosity of 1e-4 m^2/s (Ohnesorge number 0.12) lets it
settle within the run, and a static drop's pressure does not depend on viscosity.

* Young-Laplace: the mean pressure of the particles within R/2 of the centre, averaged
  over the last third of the run, is 2 sigma / R = 14.56 Pa within 25% (paper model).
* Parasitic currents: after settling, the fastest particle's speed times mu / sigma stays
  below 1e-2, every particle stays in the drop, and the speeds do not grow: the last
  third's maximum is at most that of the middle third.

The classic model's pressure jump is computed and printed beside it (the closing note of
issue 4 quotes both); it is asserted only to be finite, the point being the comparison.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.scene.loader import load_scene
from sphsolid.simulation import Simulation

pytestmark = pytest.mark.slow

R = 0.01
SIGMA = 0.0728
NU = 1e-4
RHO = 1000.0
END = 0.6


def drop_scene(model: str, Rd: float):
    d = R / Rd
    sc = load_scene("scenes/droplet.toml", [f"simulation.particle_spacing={d}",
                                            f"materials[0].kinematic_viscosity={NU}",
                                            f"physics.surface_tension.model='{model}'"])
    body = dataclasses.replace(sc.bodies[0], shape="sphere", semi_axes=None, radius=R)
    return dataclasses.replace(sc, bodies=(body,))


def run_static_drop(model: str, Rd: float = 10.0, end: float = END):
    sc = drop_scene(model, Rd)
    sim = Simulation(sc, assemble(sc))
    sim.refresh_fields()
    s = sim.state
    rec = []
    for t in np.arange(0.02, end + 1e-9, 0.02):
        sim.advance_to(t)
        c = np.median(s.x, axis=0)
        r = np.linalg.norm(s.x - c, axis=1)
        speed = np.linalg.norm(s.v, axis=1)
        rec.append((t, float(s.pressure[r < R / 2].mean()), float(speed.max()),
                    int(np.sum(r > 1.5 * R))))
    x = s.x.copy()  # in id order (storage is renumbered in cell order at frame starts)
    x[s.n_boundary:] = s.x[s.moving][s.id_order()]
    return np.array(rec), x


_RELAXED = {}


def relaxed_drop(Rd: float):
    """The paper model's static drop after 0.4 s (settled, no longer a lattice), cached."""
    if Rd not in _RELAXED:
        _RELAXED[Rd] = run_static_drop("paper_eq10", Rd, end=0.4)[1]
    return _RELAXED[Rd]


def curvature_on(x, model: str, Rd: float):
    """Both curvature figures of ``model`` on the particles ``x``: the mean over particles
    with a normal of kappa_i / (2/R) and of kappa_i r_i / 2 (r_i: distance from the
    centre, the radius of the level set through i)."""
    sc = drop_scene(model, Rd)
    asm = assemble(sc)
    asm.state.x[:] = x
    sim = Simulation(sc, asm)
    sim.refresh_fields()
    for p in sim.passes:
        if p.name in ("body_force", "surface_normal", "surface_curvature", "surface_tension"):
            p.run(sim)
    st = next(p for p in sim.passes if p.name in ("surface_normal", "surface_tension"))
    kappa = st.buf.views(sim.state)[4 if st.name == "surface_normal" else 1]
    c = np.median(x, axis=0)
    r = np.linalg.norm(x - c, axis=1)
    sel = (kappa != 0) & (r < 1.5 * R)
    Reff = (np.sum(r < 1.5 * R) * asm.d ** 3 * 3 / (4 * np.pi)) ** (1 / 3)
    return float(np.mean(kappa[sel]) * Reff / 2), float(np.mean(kappa[sel] * r[sel] / 2))


@pytest.fixture(scope="module")
def drops():
    return {m: run_static_drop(m)[0] for m in ("paper_eq10", "mueller2003")}


@pytest.mark.parametrize("Rd", [6.0, 10.0])
def test_curvature_of_relaxed_particle_spheres(Rd):
    """Relaxed spheres: the static drop's particles after 0.4 s (settled, no longer a
    lattice). Both models evaluated on the same particles. Measured, mean kappa/(2/R) and
    mean kappa_i r_i/2 (each particle against the sphere through it): R/d = 6: paper
    1.185 / 1.019, Müller 4.74 / 4.08; R/d = 10: paper 1.100 / 1.002, Müller 7.79 / 7.14.
    The paper model must be within 25% on the per-particle measure and on kappa/(2/R) at
    R/d = 10 (30% at R/d = 6, whose particles come out of a chaotic relaxation), and
    closer than Müller's on both."""
    x = relaxed_drop(Rd)
    paper = curvature_on(x, "paper_eq10", Rd)
    mueller = curvature_on(x, "mueller2003", Rd)
    print(f"relaxed sphere R/d={Rd:g}: mean kappa/(2/R) paper {paper[0]:.3f}, "
          f"mueller {mueller[0]:.3f}; mean kappa r/2 paper {paper[1]:.3f}, "
          f"mueller {mueller[1]:.3f}")
    assert abs(paper[1] - 1.0) < 0.25
    assert abs(paper[0] - 1.0) < (0.25 if Rd >= 10 else 0.30)
    assert abs(mueller[1] - 1.0) > abs(paper[1] - 1.0)
    assert abs(mueller[0] - 1.0) > abs(paper[0] - 1.0)


#: Rayleigh's l = 2 stiffness: Q = -K eps for the radial displacement eps r P2(cos theta)
#: of a sphere of radius R (area 4 pi R^2 (1 + 2/5 eps^2))
K_RAYLEIGH = 2 * SIGMA * 4 * np.pi * R * R * 0.8


def l2_displacements(x0: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The l = 2 flow map's displacement of the points ``x0`` about their centroid, split
    into its radial part ``eps r P2(cos theta) e_r`` and its tangential part
    ``-1.5 eps r sin(theta) cos(theta) e_theta`` (the latter keeps a sphere a sphere and
    only bunches or spreads its outer layer)."""
    X = x0 - x0.mean(axis=0)
    r = np.linalg.norm(X, axis=1)
    ct = X[:, 2] / r
    st = np.sqrt(np.maximum(1.0 - ct * ct, 0.0))
    phi = np.arctan2(X[:, 1], X[:, 0])
    e_r = X / r[:, None]
    e_t = np.stack([ct * np.cos(phi), ct * np.sin(phi), -st], axis=1)
    xi_r = eps * r * (1.5 * ct * ct - 0.5)   # eps r P2(cos theta)
    xi_t = -1.5 * eps * r * st * ct          # the l = 2 flow map's tangential part
    return xi_r[:, None] * e_r, xi_t[:, None] * e_t


def l2_force(sim, x) -> float:
    """Q = sum_i F_i . (-x, -y, 2z), the generalised l = 2 force of the surface-tension
    passes alone at positions x (after the neighbour, density and EOS passes)."""
    s = sim.state
    s.x[:] = x
    by_name = {p.name: p for p in sim.passes}
    for name in ("neighbors", "density", "eos"):
        by_name[name].run(sim)
    s.force[:] = 0.0
    for name in ("surface_normal", "surface_curvature", "surface_tension"):
        if name in by_name:
            by_name[name].run(sim)
    X = s.x - s.x.mean(axis=0)
    return float(np.sum(s.force * X * np.array([-1.0, -1.0, 2.0])))


def test_l2_force_follows_the_shape_not_the_packing():
    """The l = 2 check on the relaxed sphere (R/d = 10): the generalised l = 2 force of a
    radial displacement eps r P2(cos theta) must be Rayleigh's -K eps
    (K = 2 sigma 4 pi R^2 4/5) within 25%, and that of the purely tangential part of the
    l = 2 flow map, which leaves the sphere a sphere and only bunches or spreads the outer
    layer, below 0.15 K |eps|. A force that follows the outer layer's packing instead of
    the shape feeds the mode: during an oscillation the packing lags the shape. Measured
    (eps = +0.05 / -0.05): radial -0.87 / -0.90 K eps, tangential +0.00 / -0.04 K eps.
    The paper's force as printed gives +0.77 / +0.24 (the wrong sign) and -0.77 / -1.35
    on the spheres it relaxes."""
    x0 = relaxed_drop(10.0)
    sc = drop_scene("paper_eq10", 10.0)
    sim = Simulation(sc, assemble(sc))
    K = K_RAYLEIGH
    for eps in (0.05, -0.05):
        xi_r, xi_t = l2_displacements(x0, eps)
        radial = l2_force(sim, x0 + xi_r) / (K * eps)
        tangential = l2_force(sim, x0 + xi_t) / (K * eps)
        print(f"eps {eps:+.2f}: radial {radial:+.2f} K eps, tangential {tangential:+.2f} K eps")
        assert abs(radial + 1.0) < 0.25
        assert abs(tangential) < 0.15


def test_young_laplace_pressure_jump(drops):
    exact = 2 * SIGMA / R
    out = {}
    for model, rec in drops.items():
        late = rec[rec[:, 0] > 2 * END / 3]
        out[model] = late[:, 1].mean() / exact - 1.0
        print(f"{model}: inner pressure {late[:, 1].mean():.2f} Pa vs 2 sigma/R = "
              f"{exact:.2f} Pa ({out[model]:+.1%})")
    assert abs(out["paper_eq10"]) < 0.25
    assert np.isfinite(out["mueller2003"])


def test_static_drop_parasitic_currents_small_and_not_growing(drops):
    rec = drops["paper_eq10"]
    mu = RHO * NU
    mid = rec[(rec[:, 0] > END / 3) & (rec[:, 0] <= 2 * END / 3)]
    late = rec[rec[:, 0] > 2 * END / 3]
    print(f"paper_eq10: max speed {mid[:, 2].max():.2e} m/s (middle third), "
          f"{late[:, 2].max():.2e} m/s (last third); mu v / sigma = "
          f"{late[:, 2].max() * mu / SIGMA:.2e}")
    assert late[:, 2].max() * mu / SIGMA < 1e-2
    assert late[:, 2].max() <= mid[:, 2].max()
    assert np.all(rec[:, 3] == 0)


# --------------------------------------------------------------------------- Rayleigh
RAYLEIGH_T = 2 * np.pi / np.sqrt(8 * SIGMA / (RHO * R ** 3))  # l = 2: 0.2603 s
RAYLEIGH_END = 0.6  # 2.3 periods


def l2_moment(x):
    """a = (I_x - (I_y + I_z)/2) / mean(I), I_k = mean (x_k - c_k)^2: the l = 2 amplitude
    along the ellipsoid's long axis x (a = 3 eps for r = R (1 + eps P2))."""
    X = x - x.mean(axis=0)
    I = (X ** 2).mean(axis=0)
    return float((I[0] - 0.5 * (I[1] + I[2])) / I.mean())


def fit_oscillation(t, a):
    """Least-squares fit a(t) = c0 + c1 t + exp(lam t) (A cos wt + B sin wt): a grid in
    (w, lam) (periods 0.1-0.6 s, lam in [-6, 6] 1/s), linear in the other four. Returns
    (period [s], lam [1/s], amplitude at t[0], rms residual)."""
    best = None
    tt = t - t[0]
    for w in np.linspace(2 * np.pi / 0.6, 2 * np.pi / 0.1, 801):
        cw, sw = np.cos(w * tt), np.sin(w * tt)
        for lam in np.linspace(-6.0, 6.0, 121):
            e = np.exp(lam * tt)
            M = np.stack([np.ones_like(tt), tt, e * cw, e * sw], axis=1)
            c, *_ = np.linalg.lstsq(M, a, rcond=None)
            r = float(np.sum((M @ c - a) ** 2))
            if best is None or r < best[0]:
                best = (r, w, lam, c)
    r, w, lam, c = best
    return 2 * np.pi / w, lam, float(np.hypot(c[2], c[3])), float(np.sqrt(r / len(t)))


RAYLEIGH_EPS = 0.05  # the l = 2 amplitude the initial flow gives: r = R (1 + eps P2)


def run_rayleigh(model: str, Rd: float = 10.0, end: float = RAYLEIGH_END):
    """The l = 2 oscillation, started from a velocity field: ``scenes/droplet.toml`` as
    shipped (water, sigma = 0.0728 N/m, nu = 1e-6 m^2/s, c = 3 m/s, alpha = 0.1) made a
    sphere of radius R on the lattice at R/d = Rd, given the l = 2
    potential flow u = A (2x, -y, -z) with A = eps omega / 2, which carries it to
    eps = 0.05 a quarter period later. a(t) every 5 ms and the particles beyond 1.5 R."""
    sc = load_scene("scenes/droplet.toml", [f"simulation.particle_spacing={R / Rd}",
                                            f"physics.surface_tension.model='{model}'"])
    body = dataclasses.replace(sc.bodies[0], shape="sphere", semi_axes=None, radius=R)
    sc = dataclasses.replace(sc, bodies=(body,))
    asm = assemble(sc)
    s = asm.state
    X = s.x - s.x[s.moving].mean(axis=0)
    A = RAYLEIGH_EPS * (2 * np.pi / RAYLEIGH_T) / 2
    s.v[s.moving] = (A * X * np.array([2.0, -1.0, -1.0]))[s.moving]
    sim = Simulation(sc, asm)
    sim.refresh_fields()
    rec = [(0.0, l2_moment(s.x), 0)]
    for t in np.arange(0.005, end + 1e-9, 0.005):
        sim.advance_to(t)
        c = np.median(s.x, axis=0)
        far = int(np.sum(np.linalg.norm(s.x - c, axis=1) > 1.5 * R))
        rec.append((t, l2_moment(s.x), far))
    return np.array(rec)


@pytest.fixture(scope="module")
def rayleigh():
    """Both models' runs and fits. Measured (R/d = 10, 1 Numba thread, about
    2.5 min for paper_eq10 and 1.5 min for mueller2003): paper_eq10 period 0.2588 s
    (-0.6%), amplitude decaying at 1.1 1/s, rms residual 0.0017 against a fitted
    amplitude 0.138, no particle beyond 1.5 R; mueller2003: period 0.2038 s (-21.7%),
    decaying at 4.4 1/s, 49 particles beyond 1.5 R. Without the area normalisation, the
    force along the normal, the smoothed normals and the reliability ramp of
    ``surface_tension_paper`` (its docstring, step 4) the paper model does not oscillate:
    |a| reaches 2.57 and 1216 of 4224 particles leave
    (``test_l2_force_follows_the_shape_not_the_packing`` shows why)."""
    out = {}
    for model, end in (("paper_eq10", RAYLEIGH_END), ("mueller2003", 0.4)):
        rec = run_rayleigh(model, end=end)
        fit = fit_oscillation(rec[:, 0], rec[:, 1])
        out[model] = (rec, fit)
        T, lam, amp, rms = fit
        print(f"Rayleigh R/d=10 {model}: period {T:.4f} s vs {RAYLEIGH_T:.4f} s "
              f"({T / RAYLEIGH_T - 1:+.1%}), amplitude growth rate {lam:+.2f} 1/s, fitted "
              f"amplitude {amp:.3f}, rms residual {rms:.4f}, max |a| {np.abs(rec[:, 1]).max():.3f}, "
              f"particles beyond 1.5 R {int(rec[:, 2].max())}")
    return out


def test_rayleigh_drop_oscillates_and_does_not_grow(rayleigh):
    """The paper model's drop oscillates (the fit explains a(t) to within a fifth of the
    amplitude), loses no particle and does not grow: the fitted rate is <= 0 and the
    last period's largest |a - mean| is no larger than the first's. Lamb's viscous decay
    with nu + alpha h c / 10 = 3.85e-5 m^2/s would be 5 nu / R^2 = 1.9 1/s."""
    rec, (T, lam, amp, rms) = rayleigh["paper_eq10"]
    t, a = rec[:, 0], rec[:, 1] - rec[:, 1].mean()
    first = np.abs(a[t <= RAYLEIGH_T]).max()
    last = np.abs(a[t >= t[-1] - RAYLEIGH_T]).max()
    assert rms < 0.2 * amp
    assert np.all(rec[:, 2] == 0)
    assert lam <= 0.0
    assert last <= first
    assert np.isfinite(rayleigh["mueller2003"][1][0])


def test_rayleigh_period_within_10_percent(rayleigh):
    """Issue 4: the paper model's l = 2 period within 10% of 2 pi / sqrt(8 sigma/(rho R^3))
    at R/d = 10, fitted over the run's 2.3 periods. Müller 2003's is printed beside it."""
    rec, (T, lam, amp, rms) = rayleigh["paper_eq10"]
    assert abs(T / RAYLEIGH_T - 1.0) < 0.10


# ------------------------------------------------------------------ wetting of a solid
SESSILE = """
[simulation]
end_time = 0.5
fps = 10
particle_spacing = 0.001
support_ratio = 2.5
gravity = [0.0, 0.0, 0.0]
[container]
type = "floor"
lower = [-0.02, -0.02, -0.004]
upper = [0.02, 0.02, 0.03]
[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-4
surface_tension = 0.0728
[[materials]]
name = "plate"
kind = "solid"
density = 1000.0
youngs_modulus = 1.0e4
poisson_ratio = 0.3
[[bodies]]
name = "plate"
material = "plate"
shape = "box"
lower = [-0.016, -0.016, -0.003]
upper = [0.016, 0.016, 0.0]
hold_lower = [-0.02, -0.02, -0.004]
hold_upper = [0.02, 0.02, 0.001]
[[bodies]]
name = "drop"
material = "water"
shape = "sphere"
center = [0.0, 0.0, 0.0072]
radius = 0.007
[physics.pressure]
eos = "linear"
speed_of_sound = 3.0
[physics.viscosity]
[physics.elasticity]
[physics.surface_tension]
model = "paper_eq10"
"""


def sessile_drop(tmp_path, pair: float):
    """A 7 mm water drop (R/d = 7) set on a held solid plate in zero gravity, after 0.5 s:
    (footprint radius, top height) [m] above the plate's top layer."""
    text = SESSILE
    if pair > 0.0:
        text += f'[[physics.surface_tension.pairs]]\nmaterials = ["water", "plate"]\n' \
                f'coefficient = {pair}\n'
    p = tmp_path / f"sessile_{pair}.toml"
    p.write_text(text)
    scene = load_scene(str(p))
    sim = Simulation(scene, assemble(scene, str(p)))
    sim.advance_to(0.5)
    s = sim.state
    x = s.x[s.moving]
    plate, water = s.body[s.moving] == 0, s.body[s.moving] == 1
    top_layer = x[plate, 2].max()
    w = x[water]
    first = w[w[:, 2] - top_layer < 1.5 * 1e-3]
    foot = np.percentile(np.linalg.norm(first[:, :2] - w[:, :2].mean(axis=0), axis=1), 95)
    return foot + 0.5e-3, w[:, 2].max() + 0.5e-3 - top_layer


def test_a_water_solid_pair_coefficient_makes_water_bead_but_sets_no_young_angle(tmp_path):
    """What the paper's model does at a solid, measured (it has no contact-angle model;
    docs/physics.md (Surface tension) gives none). With the pair coefficient sigma/2, for
    which Young's relation would give 120 degrees, the drop beads: footprint 4.2 mm, an
    apparent angle of 144 degrees from its volume (1452 particles of 1 mm^3) and footprint
    (a cap of 120 degrees would stand on 6.4 mm). With no pair coefficient (Young: 90
    degrees) the drop's lowest layer spreads over the plate as a film (7.2 mm at 0.5 s, 8.8 mm
    at 1 s) under a drop that stays round (top 13.5-13.9 mm, 2R = 14 mm). Asserted: the
    pair coefficient shrinks the footprint by at least 1.4 (measured 1.7) and leaves it
    within 3.5-5 mm; both drops stay round."""
    foot_pair, top_pair = sessile_drop(tmp_path, 0.0364)
    foot_none, top_none = sessile_drop(tmp_path, 0.0)
    print(f"sessile drop R = 7 mm: footprint {foot_pair * 1e3:.2f} mm with the pair "
          f"coefficient sigma/2, {foot_none * 1e3:.2f} mm without; tops "
          f"{top_pair * 1e3:.2f} and {top_none * 1e3:.2f} mm")
    assert foot_none > 1.4 * foot_pair
    assert 3.5e-3 < foot_pair < 5.0e-3
    assert top_pair > 12.5e-3 and top_none > 12.5e-3
