"""Particle shifting (Lind et al. 2012, ``physics/particle_shifting_lind2012.py``), unit level.

Particles are placed by hand and the compiled kernels are called with brute-force
neighbour lists and number-density volumes (Eq. 5), as in ``test_surface_tension.py``.
H = 2.5 d, h = H/2. The Rayleigh drop that needs it is in
``test_validation_surface_tension.py``.
"""
from __future__ import annotations

import numpy as np

from sphsolid.kernels import CUBIC, lattice_sum
from sphsolid.neighbors import brute_force_neighbors
from sphsolid.physics.density import NUMBER_DENSITY, compute_density
from sphsolid.physics.particle_shifting_lind2012 import (apply_shift, concentration_gradient,
                                                         shift_displacements)
from sphsolid.scene.loader import load_scene
from sphsolid.assemble import assemble
from sphsolid.simulation import Simulation

D = 0.001
H = 2.5 * D
h = 0.5 * H


def lattice_box(nx, ny, nz):
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1)
    return (g.reshape(-1, 3) + 0.5) * D


def lattice_sphere(r_over_d):
    n = int(2 * r_over_d + 2)
    x = lattice_box(n, n, n)
    c = x.mean(0)
    return x[np.linalg.norm(x - c, axis=1) <= r_over_d * D]


def shift_once(x, coefficient=0.1, threshold=0.3, max_shift=0.1, kind=None):
    """One shifting pass on the particles ``x`` (changed in place); returns (dr, density)."""
    n = len(x)
    rest = np.full(n, 1000.0)
    mass = rest / lattice_sum(CUBIC, D, H)
    start, index = brute_force_neighbors(x, H, 0)
    density = np.empty(n)
    volume = np.empty(n)
    compute_density(NUMBER_DENSITY, CUBIC, H, 0, x, mass, rest, volume, start, index, density)
    grad_c = np.zeros((n, 3))
    dr = np.zeros((n, 3))
    kind = np.zeros(n, np.int8) if kind is None else kind
    concentration_gradient(CUBIC, H, 0, x, volume, start, index, grad_c)
    shift_displacements(CUBIC, H, h, coefficient, threshold, max_shift, 0, x, volume, kind,
                        grad_c, start, index, dr)
    apply_shift(0, x, dr)
    return dr, density


def test_a_lattice_does_not_shift():
    """On a lattice grad C is 0 wherever neither i's support nor its neighbours' supports
    are truncated (2 H from every face), so that interior does not move at all; a face
    particle's grad C is normal to the face and is projected out. What is left near a
    face comes from the edges, whose gradients tilt the smoothed normal of particles
    within 2 H of them (measured: 6.3e-7 m = 5e-4 h at most), and the edges and corners
    themselves move by less than the cap."""
    x = lattice_box(14, 14, 14)
    x0 = x.copy()
    dr, _ = shift_once(x)
    g = np.rint(x0 / D - 0.5).astype(int)
    interior = np.all((g >= 5) & (g <= 8), axis=1)
    on_edge = np.sum((g <= 2) | (g >= 11), axis=1) >= 2
    assert np.abs(dr[interior]).max() < 1e-18
    assert np.abs(dr[~interior & ~on_edge]).max() < 1e-3 * h
    assert np.linalg.norm(dr, axis=1).max() <= 0.1 * h * (1 + 1e-12)


def test_jittered_interior_becomes_uniform():
    """A lattice jittered by 0.15 d: 20 shifts (D = 0.1 h^2) bring the interior's number
    density scatter down by more than half (measured: 0.032 -> 0.010 relative std)."""
    rng = np.random.default_rng(1)
    x = lattice_box(12, 12, 12) + rng.uniform(-0.15, 0.15, (1728, 3)) * D
    g = np.rint(lattice_box(12, 12, 12) / D - 0.5)
    inner = np.all((g >= 3) & (g <= 8), axis=1)
    _, rho0 = shift_once(x.copy(), coefficient=1e-12)
    for _ in range(20):
        _, rho = shift_once(x)
    before = rho0[inner].std() / rho0[inner].mean()
    after = rho[inner].std() / rho[inner].mean()
    print(f"interior density scatter {before:.3f} -> {after:.3f}")
    assert after < 0.5 * before


def test_surface_layer_shifts_along_the_surface_only():
    """A slab whose top layer is jittered in its own plane by 0.2 d: there the shifts are
    along the surface (mean |dr_z| under 10% of the mean in-plane shift; the smoothed
    normal tilts with the jitter, measured 4%), and after 20 shifts the layer's mean
    height has moved by under 0.02 d (measured +0.010 d; 100 shifts: -0.006 d; the
    layer settles toward the hollows of the one below)."""
    rng = np.random.default_rng(2)
    x = lattice_box(14, 14, 7)
    top = np.isclose(x[:, 2], x[:, 2].max())
    x[top, :2] += rng.uniform(-0.2, 0.2, (top.sum(), 2)) * D
    z0 = x[top, 2].copy()
    dr, _ = shift_once(x)
    sel = top & np.all((x[:, :2] > 3 * D) & (x[:, :2] < 11 * D), axis=1)
    ratio = np.abs(dr[sel, 2]).mean() / np.linalg.norm(dr[sel, :2], axis=1).mean()
    for _ in range(19):
        shift_once(x)
    dz = np.mean(x[top, 2] - z0) / D
    print(f"top layer: mean |dr_z| / mean |dr_xy| = {ratio:.3f}; mean height change "
          f"{dz:+.4f} d")
    assert ratio < 0.1
    assert abs(dz) < 0.02


def test_free_surface_form_keeps_a_drop_together():
    """A lattice sphere of radius 6 d, 50 shifts. With Lind et al.'s free-surface form
    (tangential only near the surface) its radius of gyration changes by under 1%; with
    the plain Fickian law everywhere (threshold too high to find the surface) the outer
    particles are pushed out (measured: -0.1% against +24%)."""
    x0 = lattice_sphere(6)
    rg = lambda x: np.sqrt(np.mean(np.sum((x - x.mean(0)) ** 2, axis=1)))
    with_surface = x0.copy()
    plain = x0.copy()
    for _ in range(50):
        shift_once(with_surface)
        shift_once(plain, threshold=1e9)
    a = rg(with_surface) / rg(x0) - 1.0
    b = rg(plain) / rg(x0) - 1.0
    print(f"radius of gyration: free-surface form {a:+.4f}, plain {b:+.4f}")
    assert abs(a) < 0.01
    assert b > 0.1


def test_solids_do_not_shift_and_the_cap_holds():
    rng = np.random.default_rng(3)
    x = lattice_box(8, 8, 8) + rng.uniform(-0.3, 0.3, (512, 3)) * D
    kind = np.zeros(512, np.int8)
    kind[::2] = 1
    dr, _ = shift_once(x, coefficient=1.0, max_shift=0.05, kind=kind)
    assert np.all(dr[kind == 1] == 0.0)
    assert np.abs(dr[kind == 0]).max() > 0.0
    assert np.linalg.norm(dr, axis=1).max() <= 0.05 * h * (1 + 1e-12)


def test_a_scene_without_the_table_has_no_shifting_pass():
    """An effect the scene does not name costs nothing: no pass; with the table the pass
    runs after the integration."""
    plain = load_scene("scenes/droplet.toml", ["simulation.particle_spacing=0.002"])
    if plain.physics.particle_shifting is not None:  # the shipped scene names it
        import dataclasses
        plain = dataclasses.replace(plain, physics=dataclasses.replace(
            plain.physics, particle_shifting=None))
    names = Simulation(plain, assemble(plain)).pass_names
    assert "particle_shifting" not in names
    shifted = load_scene("scenes/droplet.toml", ["simulation.particle_spacing=0.002",
                                                 "physics.particle_shifting.coefficient=0.1"])
    names = Simulation(shifted, assemble(shifted)).pass_names
    assert names.index("particle_shifting") == names.index("integrate") + 1
