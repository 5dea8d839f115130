"""Density (paper Eq. (1) and Eq. (5)) and the Akinci 2012 walls with their flat-wall
calibration (docs/physics.md (Kernel and density; Kernel identities; Walls)).

* A lattice at rest with ``m = rho0 / lattice_sum`` has its rest density in the interior,
  for both density models and both kernel sets.
* At a 1:10 interface the number density of Eq. (5) keeps every particle at its own rest
  density; the standard Eq. (1) makes the light particles next to the heavy phase
  over-dense by a factor of ~2.3 (cubic) / ~2.7 (poly6), measured here.
* In an assembled closed box the fluid layer on the floor has exactly rho0 right after
  ``refresh_fields`` because of ``flat_wall_calibration``; without the calibration
  (Akinci's V_b as is) it would be ~2.6% over-dense.
"""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.kernels import KERNEL_SETS, lattice_sum
from sphsolid.neighbors import CellList, brute_force_neighbors
from sphsolid.physics.boundary_akinci2012 import akinci_volumes, flat_wall_calibration
from sphsolid.physics.density import DENSITY_MODELS, compute_density
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation
from sphsolid.state import Kind


def lattice(nx, ny, nz, d, origin=(0.0, 0.0, 0.0)):
    g = np.meshgrid(*[(np.arange(k) + 0.5) * d for k in (nx, ny, nz)], indexing="ij")
    return np.ascontiguousarray(np.stack([c.ravel() for c in g], axis=1) + np.asarray(origin))


def density(model, kid, H, x, mass, rest_density, volume, nb=0):
    start, index = brute_force_neighbors(x, H, nb)
    rho = np.zeros(len(x))
    vol = volume.copy()
    compute_density(DENSITY_MODELS[model], kid, H, nb, x, mass, rest_density, vol, start, index,
                    rho)
    return rho, vol


# --------------------------------------------------------------------------- lattice at rest
@pytest.mark.parametrize("support_ratio", [2.0, 2.6])
@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
@pytest.mark.parametrize("model", sorted(DENSITY_MODELS))
def test_lattice_at_rest_has_rest_density(model, kernel_set, support_ratio):
    d = 0.02
    H = support_ratio * d
    kid = KERNEL_SETS[kernel_set].value
    rho0 = 1000.0
    n = 10
    x = lattice(n, n, n, d)
    delta0 = lattice_sum(kid, d, H)
    mass = np.full(len(x), rho0 / delta0)
    rho, vol = density(model, kid, H, x, mass, np.full(len(x), rho0), np.zeros(len(x)))
    k = np.rint(x / d - 0.5).astype(int)
    m = int(np.ceil(support_ratio))
    inner = np.all((k >= m) & (k <= n - 1 - m), axis=1)
    assert inner.sum() >= 8
    np.testing.assert_allclose(rho[inner], rho0, rtol=1e-10)
    # the current volume is m / rho, i.e. 1 / delta0 inside
    np.testing.assert_allclose(vol[inner], 1.0 / delta0, rtol=1e-10)
    np.testing.assert_allclose(vol, mass / rho, rtol=1e-14)
    # the free surface is under-dense (truncated support), never over-dense
    assert np.all(rho <= rho0 * (1 + 1e-10))
    assert rho[~inner].min() < 0.9 * rho0


# --------------------------------------------------------------------------- 1:10 interface
def interface_density(model, kernel_set):
    """Two half-space lattices: light (rho0 1000) below z = 0, heavy (rho0 10000) above."""
    d = 0.02
    H = 2.0 * d
    kid = KERNEL_SETS[kernel_set].value
    n, half = 10, 5
    x = lattice(n, n, 2 * half, d, origin=(0.0, 0.0, -half * d))
    rest = np.where(x[:, 2] < 0.0, 1000.0, 10000.0)
    delta0 = lattice_sum(kid, d, H)
    mass = rest / delta0
    rho, _ = density(model, kid, H, x, mass, rest, np.zeros(len(x)))
    k = np.rint(x[:, :2] / d - 0.5).astype(int)
    inner_xy = np.all((k >= 2) & (k <= n - 3), axis=1)
    light_at_interface = inner_xy & np.isclose(x[:, 2], -0.5 * d)
    heavy_at_interface = inner_xy & np.isclose(x[:, 2], 0.5 * d)
    kz = np.rint(x[:, 2] / d - 0.5).astype(int)
    inner = inner_xy & (kz >= -half + 2) & (kz <= half - 3)
    assert light_at_interface.sum() == (n - 4) ** 2
    return rho / rest, light_at_interface, heavy_at_interface, inner


@pytest.mark.parametrize("kernel_set", sorted(KERNEL_SETS))
def test_number_density_keeps_a_1_to_10_interface_sharp(kernel_set):
    ratio, light, heavy, inner = interface_density("number_density", kernel_set)
    # Eq. (5): every interior particle, on either side and right at the interface, is exact
    np.testing.assert_allclose(ratio[light], 1.0, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ratio[heavy], 1.0, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ratio[inner], 1.0, rtol=0, atol=1e-10)


@pytest.mark.parametrize("kernel_set, expected", [("cubic", 2.35), ("mueller2003", 2.72)])
def test_standard_density_smears_a_1_to_10_interface(kernel_set, expected):
    ratio, light, heavy, inner = interface_density("standard", kernel_set)
    # Eq. (1): a light particle next to the heavy phase counts heavy masses in its sum.
    # Measured: rho/rho0 = 2.35 (cubic, H = 2d) and 2.72 (poly6, H = 2d) for the light layer,
    # i.e. 1 + 9 f with f the fraction of the lattice kernel sum in the neighbouring half-space
    # (0.150 cubic, 0.191 poly6); the heavy layer is under-dense (1 - 0.9 f).
    f_light = ratio[light]
    np.testing.assert_allclose(f_light, f_light[0], rtol=1e-10)  # the same along the interface
    assert f_light[0] > 2.0, f_light[0]
    assert f_light[0] == pytest.approx(expected, abs=0.01)
    frac = (f_light[0] - 1.0) / 9.0
    np.testing.assert_allclose(ratio[heavy], 1.0 - 0.9 * frac, rtol=1e-10)
    # away from the interface (more than H from it) Eq. (1) is exact too
    kz_ok = inner & (np.abs(ratio - 1.0) < 1e-10)
    assert kz_ok.sum() > 0


# --------------------------------------------------------------------------- walls
BOX_SCENE = """
[simulation]
end_time = 0.01
fps = 100
particle_spacing = {d}
support_ratio = {ratio}
kernel = "{kernel}"

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [{wx}, {wy}, 0.2]
layers = {layers}

[[materials]]
name = "water"
density = {rho0}

[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [{wx}, {wy}, 0.12]

[physics.pressure]
speed_of_sound = 20.0
"""


def box_scene(tmp_path, d=0.02, ratio=2.0, kernel="cubic", layers=2, wx=0.2, wy=0.16,
              rho0=1000.0):
    p = tmp_path / "box.toml"
    p.write_text(textwrap.dedent(BOX_SCENE.format(d=d, ratio=ratio, kernel=kernel, layers=layers,
                                                  wx=wx, wy=wy, rho0=rho0)), encoding="utf-8")
    scene = load_scene(p)
    return scene, assemble(scene, p)


def fluid_layers(asm):
    s = asm.state
    x = s.x[s.moving]
    k = np.rint((x - asm.box_lo) / asm.d - 0.5).astype(int)
    n_side = np.rint((asm.box_hi - asm.box_lo) / asm.d).astype(int)
    return k, n_side


def test_closed_box_floor_layer_has_rest_density(tmp_path):
    scene, asm = box_scene(tmp_path)
    s = asm.state
    nb = s.n_boundary
    assert nb == asm.n_walls > 0
    assert np.all(s.kind[:nb] == Kind.BOUNDARY) and np.all(s.kind[nb:] == Kind.FLUID)
    delta0 = lattice_sum(asm.kernels.value, asm.d, asm.H)
    np.testing.assert_allclose(s.mass[nb:], 1000.0 / delta0, rtol=1e-14)

    sim = Simulation(scene, asm)
    sim.refresh_fields()
    rho = s.density[nb:].copy()
    k, n_side = fluid_layers(asm)
    away = np.all((k[:, :2] >= 2) & (k[:, :2] <= n_side[:2] - 3), axis=1)
    first = away & (k[:, 2] == 0)     # one spacing above the floor wall's first sheet
    second = away & (k[:, 2] == 1)
    assert first.sum() == (n_side[0] - 4) * (n_side[1] - 4)
    # flat wall under the particle: the calibration makes it exact
    np.testing.assert_allclose(rho[first], 1000.0, rtol=1e-6)
    np.testing.assert_allclose(rho[second], 1000.0, rtol=1e-6)
    # the pressure of the EOS follows: zero on the calibrated floor
    np.testing.assert_allclose(s.pressure[nb:][first], 0.0, atol=1e-6 * 20.0 ** 2 * 1000.0)

    # the calibration factor for cubic H = 2d, two layers (docs/physics.md (Walls): 1.026 -> 1)
    cal = asm.wall_calibration
    assert cal == pytest.approx(flat_wall_calibration(asm.kernels.value, asm.d, asm.H, 2, delta0),
                                rel=1e-14)
    assert 0.82 < cal < 0.88, cal

    # Akinci's V_b as is: 1.176 d^3 under the interior of the floor (docs/physics.md (Walls))
    raw_vb = s.volume[:nb] / cal
    np.testing.assert_allclose(raw_vb, akinci_volumes(s.x[:nb], asm.kernels.value, asm.H),
                               rtol=1e-12)
    xb = s.x[:nb]
    under = (xb[:, 2] < 0) & np.all((xb[:, :2] > 2 * asm.d) & (xb[:, :2] < asm.box_hi[:2] - 2 * asm.d),
                                    axis=1)
    assert under.sum() > 0
    np.testing.assert_allclose(raw_vb[under], raw_vb[under][0], rtol=1e-12)
    assert raw_vb[under][0] / asm.d ** 3 == pytest.approx(1.176, abs=2e-3)

    # without the calibration (factor 1) the first layer is over-dense by more than 2%
    s.volume[:nb] = raw_vb
    sim.refresh_fields()
    rho_raw = s.density[nb:].copy()
    over = rho_raw[first] / 1000.0 - 1.0
    assert np.all(over > 0.02), over.min()
    assert over.mean() == pytest.approx(0.026, abs=0.002)
    # and the wall-free part alone (V_b = 0) is under-dense: ~0.85 rho0
    s.volume[:nb] = 0.0
    sim.refresh_fields()
    rho_fluid = s.density[nb:].copy()
    assert np.all(rho_fluid[first] / 1000.0 < 0.9)
    # the factor the assembled box needs, (rho0 - fluid part) / (raw wall part), is the
    # calibration factor, for every particle of the first layer
    needed = (1000.0 - rho_fluid[first]) / (rho_raw[first] - rho_fluid[first])
    np.testing.assert_allclose(needed, cal, rtol=1e-9)
    # the second layer does not reach the wall (the first sheet is 2d = H away)
    np.testing.assert_allclose(rho_raw[second], rho_fluid[second], rtol=1e-12)
    s.volume[:nb] = raw_vb * cal
    print(f"flat-wall calibration factor {cal:.6f}; uncalibrated first layer "
          f"rho/rho0 = {1 + over.mean():.5f}; fluid part alone {rho_fluid[first].mean() / 1000:.5f}")


@pytest.mark.parametrize("rho0", [100.0, 10000.0])
def test_wall_term_weighs_as_the_fluid_it_stands_in_for(tmp_path, rho0):
    """The wall term is rho0_i sum_b V_b W_ib with the fluid particle's own rest density
    (docs/physics.md (Kernel and density)): a 100 or 10,000 kg/m^3 fluid on the calibrated
    floor has its rest density there, as water does (a hard-coded 1000 would give 10x or
    0.1x the wall share)."""
    scene, asm = box_scene(tmp_path, rho0=rho0)
    sim = Simulation(scene, asm)
    sim.refresh_fields()
    s = asm.state
    nb = s.n_boundary
    k, n_side = fluid_layers(asm)
    away = np.all((k[:, :2] >= 2) & (k[:, :2] <= n_side[:2] - 3), axis=1)
    first = away & (k[:, 2] == 0)
    assert first.sum() > 0
    np.testing.assert_allclose(s.density[nb:][first], rho0, rtol=1e-6)


@pytest.mark.parametrize("kernel, ratio, layers", [("cubic", 2.6, 2), ("cubic", 2.0, 1),
                                                   ("mueller2003", 2.0, 2), ("cubic", 2.0, 3)])
def test_calibration_holds_for_other_kernels_and_layers(tmp_path, kernel, ratio, layers):
    scene, asm = box_scene(tmp_path, d=0.02, ratio=ratio, kernel=kernel, layers=layers,
                           wx=0.24, wy=0.24)
    s = asm.state
    nb = s.n_boundary
    Simulation(scene, asm).refresh_fields()
    k, n_side = fluid_layers(asm)
    m = int(np.ceil(ratio))
    # "away from the side walls" means that no floor particle the fluid particle sees has a
    # side-wall particle in its own support (those V_b differ from the flat-wall value):
    # with H = 2.6d a margin of m = 3 spacings leaves a 2e-6 residual from floor particles
    # near the edge (a side-wall particle at 2.24 d < H counts in their V_b); m + 1 is clean
    margin = m + 1
    away = np.all((k[:, :2] >= margin) & (k[:, :2] <= n_side[:2] - 1 - margin), axis=1)
    assert away.sum() > 0
    for layer in range(m):
        sel = away & (k[:, 2] == layer)
        # the calibration is defined on layer 0; the deeper layers that still see the wall
        # (only with H > 2d) come out exact too (they agree to 1e-9, so a 5% bound would
        # hide a fault)
        np.testing.assert_allclose(s.density[nb:][sel], 1000.0, rtol=1e-6)


def test_cell_list_and_brute_force_give_the_same_density(tmp_path):
    scene, asm = box_scene(tmp_path)
    s = asm.state
    sim = Simulation(scene, asm)
    sim.refresh_fields()
    a = s.density.copy()
    start, index = brute_force_neighbors(s.x, asm.H, s.n_boundary)
    b = np.zeros_like(a)
    vol = s.volume.copy()
    compute_density(DENSITY_MODELS[scene.simulation.density_model], asm.kernels.value, asm.H,
                    s.n_boundary, s.x, s.mass, s.rest_density, vol, start, index, b)
    # the cell list lists neighbours in its stencil order, the brute force in index order:
    # the same sums in another order, equal to round-off (a 30-term sum: ~1e-15)
    np.testing.assert_allclose(a[s.n_boundary:], b[s.n_boundary:], rtol=1e-13, atol=0.0)
    assert isinstance(sim.cells, CellList)


@pytest.mark.parametrize("kernel, ratio, tol", [("cubic", 2.0, 1e-6), ("cubic", 2.6, 5e-3),
                                                ("mueller2003", 2.0, 5e-3)])
def test_uniform_pressure_pushes_no_fluid_particle_off_the_floor(tmp_path, kernel, ratio, tol):
    """Pressure mirroring (Akinci et al. 2012; ``pressure_wcsph.pressure_pair``): a wall
    particle takes the fluid particle's own pressure. In a fluid at rest at one uniform
    pressure P, the particles of the floor layers (away from the side walls) then feel no
    net pressure force, in both the pressure pass and the fused pressure + artificial
    viscosity pass: the calibrated wall volumes complete the gradient sum of the cut
    support. Without mirroring (P_b = 0) they would
    be pushed by P V_i sum_b V_b grad W, the scale the bound is relative to. The
    calibration makes the density exact; the gradient sum is complete to 1e-9 at H = 2d
    with the cubic spline and to about 1.4e-3 at H = 2.6d (measured)."""
    from sphsolid.physics.pressure_av_fused import pressure_and_viscosity_force
    from sphsolid.physics.pressure_wcsph import pressure_force

    scene, asm = box_scene(tmp_path, d=0.02, ratio=ratio, kernel=kernel, wx=0.24, wy=0.24)
    s = asm.state
    nb = s.n_boundary
    Simulation(scene, asm).refresh_fields()
    grad = asm.kernels.gradient
    start, index = brute_force_neighbors(s.x, asm.H, nb)
    P = 5.0e3  # Pa
    pressure = np.zeros(len(s.x))
    pressure[nb:] = P
    k, n_side = fluid_layers(asm)
    margin = int(np.ceil(ratio)) + 1
    away = np.all((k[:, :2] >= margin) & (k[:, :2] <= n_side[:2] - 1 - margin), axis=1)
    floor = away & (k[:, 2] < int(np.ceil(ratio)))
    assert floor.sum() > 0
    forces = {}
    for name in ("pressure", "fused"):
        f = np.zeros_like(s.x)
        if name == "pressure":
            pressure_force(grad, asm.H, nb, s.x, s.volume, pressure, start, index, f)
        else:
            pressure_and_viscosity_force(grad, asm.H, 0.0, asm.c, nb, s.x, np.zeros_like(s.x),
                                         s.mass, s.density, s.rest_density, s.volume,
                                         pressure, start, index, f)
        forces[name] = f[nb:][floor]
    # scale: P V_i |sum_b V_b grad_i W_ib| on the first layer, computed directly
    scale = 0.0
    for i in np.flatnonzero(floor)[:50] + nb:
        g = np.zeros(3)
        for kk in range(start[i - nb], start[i - nb + 1]):
            j = index[kk]
            if j < nb:
                r = s.x[i] - s.x[j]
                dist = np.linalg.norm(r)
                if dist > 0:
                    from sphsolid.kernels import dw
                    g += s.volume[j] * dw(grad, dist, asm.H) * r / dist
        scale = max(scale, P * s.volume[i] * np.linalg.norm(g))
    assert scale > 0.0
    for name, f in forces.items():
        assert np.abs(f).max() < tol * scale, (name, np.abs(f).max(), scale)
