"""Validation of the elastic solid and its coupling to fluid (docs/validation.md
(Cantilever first mode; Floating block; Heavy sphere added mass)).

All slow: each is a full run. Measured figures are printed (``pytest -s -m slow``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation
from sphsolid.physics.hold import Hold

SCENES = Path(__file__).resolve().parents[2] / "scenes"
pytestmark = pytest.mark.slow


def make_sim(path, overrides=()) -> Simulation:
    scene = load_scene(path, list(overrides))
    sim = Simulation(scene, assemble(scene, path))
    sim.refresh_fields()
    return sim


def test_cantilever_first_mode_period_matches_euler_bernoulli():
    """scenes/elastic_plate.toml: a clamped square beam, L = 0.2 m, t = 0.02 m, E = 1e7 Pa,
    rho = 1000 kg/m^3, released straight under gravity, oscillates in its first mode about
    its sag. Euler-Bernoulli: omega = (1.8751/L)^2 t sqrt(E/(12 rho)) -> T = 0.1239 s.
    Within 10%. Also pins the force's factor: a factor 2 in stiffness would give 0.71 T."""
    L, t, E, rho = 0.2, 0.02, 1e7, 1000.0
    T_eb = 2 * math.pi / ((1.8751 / L) ** 2 * t * math.sqrt(E / (12 * rho)))
    sim = make_sim(SCENES / "elastic_plate.toml", ["simulation.end_time=0.3"])
    s = sim.state
    d = sim.asm.d
    tip = s.n_boundary + np.nonzero(s.x[s.moving, 0] > L - d)[0]
    z0 = s.x[tip, 2].mean()
    ts, zs = [], []
    while sim.t < 0.3 - 1e-12:
        sim.advance_to(round(sim.t + 0.001, 9))
        ts.append(sim.t)
        zs.append(s.x[tip, 2].mean() - z0)
    ts, zs = np.array(ts), np.array(zs)
    zc = zs - 0.5 * (zs.max() + zs.min())
    down = [ts[i] - zc[i] * (ts[i + 1] - ts[i]) / (zc[i + 1] - zc[i])
            for i in range(len(zc) - 1) if zc[i] > 0 >= zc[i + 1]]
    period = float(np.mean(np.diff(down)))
    # static sag q L^4 / (8 E I): the oscillation swings between 0 and about twice it
    sag = 1.5 * rho * 9.81 * L ** 4 / (E * t ** 2)
    print(f"cantilever period {period:.4f} s vs Euler-Bernoulli {T_eb:.4f} s "
          f"({(period - T_eb) / T_eb:+.1%}); tip swing {zs.min() * 1e3:.2f} mm "
          f"(2 x static sag {2 * sag * 1e3:.2f} mm)")
    assert len(down) >= 2
    assert abs(period - T_eb) / T_eb < 0.10
    assert np.all(np.isfinite(s.x))


FLOAT_SCENE = """
[simulation]
end_time = 3.0
fps = 20
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]
[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.6, 0.08, 0.7]
[[materials]]
name = "water"
density = 1000.0
[[materials]]
name = "block"
kind = "solid"
density = {rho_s}
youngs_modulus = 3.0e5
poisson_ratio = 0.3
[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.6, 0.08, 0.3]
[[bodies]]
name = "block"
material = "block"
shape = "box"
lower = [0.22, 0.0, {z0}]
upper = [0.38, 0.08, {z1}]
{hold}
[physics.pressure]
eos = "linear"
[physics.artificial_viscosity]
alpha = 0.1
[physics.elasticity]
"""


def test_floating_block_immersion_depth_matches_archimedes(tmp_path):
    """A block of density ratio 0.5, 12 d tall, set on the water of a quasi-2D tank (its
    full depth between glass walls): it settles with half its height submerged, measured
    from the free surface far from it. Within max(10%, one spacing d) of Archimedes."""
    d, height = 0.02, 0.24
    p = tmp_path / "float.toml"
    p.write_text(FLOAT_SCENE.format(rho_s=500.0, z0=0.3, z1=0.3 + height, hold=""))
    sim = make_sim(p)
    s = sim.state
    body = s.body[s.moving]
    block = s.n_boundary + np.nonzero(body == 1)[0]
    water = s.n_boundary + np.nonzero(body == 0)[0]
    depths = []
    for k in range(1, 61):
        sim.advance_to(0.05 * k)
        if sim.t < 2.0 - 1e-9:
            continue
        xw = s.x[water]
        far = (xw[:, 0] < 0.12) | (xw[:, 0] > 0.48)
        surface = np.percentile(xw[far, 2], 99) + 0.5 * d  # top layer's upper edge
        bottom = s.x[block, 2].min() - 0.5 * d
        depths.append(surface - bottom)
    depth = float(np.mean(depths))
    expected = 0.5 * height
    print(f"floating block: immersion {depth * 100:.2f} cm vs Archimedes {expected * 100:.2f} cm "
          f"({(depth - expected) / expected:+.1%})")
    assert abs(depth - expected) <= max(0.10 * expected, d)


def test_heavy_sphere_initial_acceleration_includes_added_mass(tmp_path):
    """A sphere of density ratio 10, held fully submerged while the water settles, then
    released: its initial acceleration is g (rho_s - rho_f) / (rho_s + C_a rho_f) with
    C_a = 0.5 (0.857 g), within 10%, and nearer to it than to the 0.9 g of buoyancy
    without added mass (5% away: a 15% band alone could not tell them apart). Measured
    0.804 g (-6.2%; R = 4 d, and the tank's walls add to C_a)."""
    d, R = 0.02, 0.08
    text = """
[simulation]
end_time = 1.0
fps = 20
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]
gravity_ramp = 0.3
[container]
lower = [0.0, 0.0, 0.0]
upper = [0.4, 0.4, 0.44]
[[materials]]
name = "water"
density = 1000.0
[[materials]]
name = "heavy"
kind = "solid"
density = 10000.0
youngs_modulus = 1.0e7
[[bodies]]
name = "sphere"
material = "heavy"
shape = "sphere"
center = [0.2, 0.2, 0.25]
radius = 0.08
hold_lower = [0.0, 0.0, 0.0]
hold_upper = [0.4, 0.4, 0.44]
[[bodies]]
name = "water"
material = "water"
shape = "mesh"
file = "water.obj"
[physics.pressure]
eos = "linear"
speed_factor = 20
[physics.artificial_viscosity]
alpha = 0.1
[physics.elasticity]
"""
    import trimesh

    # water: the tank up to 0.4 m with a spherical hole for the sphere (a closed mesh)
    tank = trimesh.creation.box(bounds=[[0, 0, 0], [0.4, 0.4, 0.4]])
    hole = trimesh.creation.icosphere(subdivisions=4, radius=R + 0.2 * d)
    hole.apply_translation([0.2, 0.2, 0.25])
    water = trimesh.util.concatenate([tank, hole.copy()])
    water.faces[len(tank.faces):] = water.faces[len(tank.faces):, ::-1]  # hole inward
    water.export(tmp_path / "water.obj")
    p = tmp_path / "heavy.toml"
    p.write_text(text)
    sim = make_sim(p)
    s = sim.state
    sphere = s.n_boundary + np.nonzero(s.body[s.moving] == 0)[0]
    sim.advance_to(0.6)  # gravity ramped up, water settled around the held sphere
    sim.passes = tuple(q for q in sim.passes if not isinstance(q, Hold))  # release
    z0 = s.x[sphere, 2].mean()
    t0 = sim.t
    ts, dz = [], []
    for k in range(1, 11):
        sim.advance_to(t0 + 0.005 * k)
        ts.append(sim.t - t0)
        dz.append(s.x[sphere, 2].mean() - z0)
    ts, dz = np.array(ts), np.array(dz)
    a = -2.0 * np.sum(dz * ts ** 2) / np.sum(ts ** 4)  # least squares dz = -a t^2 / 2
    g = 9.81
    expected = g * (10000 - 1000) / (10000 + 0.5 * 1000)
    print(f"heavy sphere: a0 = {a:.3f} m/s^2 = {a / g:.3f} g vs {expected / g:.3f} g "
          f"({(a - expected) / expected:+.1%}); fell {-dz[-1] * 1000:.2f} mm")
    no_added_mass = g * (10000 - 1000) / 10000
    assert abs(a - expected) / expected < 0.10
    assert a < 0.5 * (expected + no_added_mass)
