"""The values of the time-step limits (docs/physics.md (Time step)) and the integrator's
order, each computed here from its own formula: tests/cli/test_run.py checks that the step
takes the smallest limit and lands on the frames, with the limits rebuilt from the
assembly's own numbers, so a wrong constant, length or speed there would go unseen."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.physics.integrator import integrate
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def limits(name, overrides=(), v_max=0.0, a_max=0.0):
    path = SCENES / name
    scene = load_scene(path, list(overrides))
    asm = assemble(scene, path)
    sim = Simulation(scene, asm)
    out = {}
    for p in sim.passes:
        for key, value in p.dt_limits(sim, v_max, a_max) if hasattr(p, "dt_limits") else ():
            out[key] = min(value, out.get(key, math.inf))
    return scene, asm, out


def test_an_emitted_fluid_s_viscosity_sets_the_viscous_limit():
    """duck_stream's water comes only from its tap: with a viscosity of 0.5 m^2/s it must
    set 0.125 h^2 / nu (a scan of the bodies alone gives the duck's nu_max of 1e-6 and a
    step 4 times too long)."""
    nu = 0.5
    scene, asm, lim = limits("duck_stream.toml", ["materials[0].kinematic_viscosity=0.5",
                                                  "physics.viscosity={}"])
    assert asm.nu_max == nu
    h = 0.5 * scene.simulation.support_ratio * scene.simulation.particle_spacing
    assert lim["viscous"] == pytest.approx(0.125 * h * h / nu, rel=1e-12)



def test_the_viscous_limit_takes_the_pair_viscosity_between_materials():
    """duck_float: water (1000 kg/m^3) and a duck (100 kg/m^3), both nu = 0.01 m^2/s. Eq. (7)
    gives a duck particle next to water the viscosity (mu_w + mu_d) / (2 rho_d) = 5.5 nu,
    and the limit is 0.125 h^2 over that, not over nu alone."""
    nu = 0.01
    scene, asm, lim = limits("duck_float.toml", ["materials[0].kinematic_viscosity=0.01",
                                                 "materials[1].kinematic_viscosity=0.01",
                                                 "physics.viscosity={}"])
    assert asm.nu_max == pytest.approx((1000.0 + 100.0) * nu / (2.0 * 100.0), rel=1e-12)
    assert lim["viscous"] == pytest.approx(0.125 * asm.h ** 2 / asm.nu_max, rel=1e-12)


@pytest.mark.parametrize("ratio", [10.0, 100.0])
def test_a_light_particle_in_viscous_water_is_stable_at_the_pair_limit(ratio):
    """Why the pair viscosity sets the limit: one light particle (rho0 / ratio, the same nu)
    moving in a block of water, stepped by Eq. (7) alone with explicit Euler. At 0.125 h^2
    over the effective viscosity its speed decays; at 0.125 h^2 / nu (the old limit) it
    grows without bound."""
    from sphsolid.kernels import KERNEL_SETS, lattice_sum
    from sphsolid.neighbors import brute_force_neighbors
    from sphsolid.physics.viscosity_paper import max_effective_viscosity, viscosity_force

    ks = KERNEL_SETS["cubic"]
    d = 0.01
    H = 2.0 * d
    h = 0.5 * H
    a = (np.arange(9) + 0.5) * d
    x = np.ascontiguousarray(np.stack([c.ravel() for c in np.meshgrid(a, a, a,
                                                                     indexing="ij")], 1))
    vol = np.full(len(x), 1.0 / lattice_sum(ks.value, d, H))
    centre = int(np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1)))
    rho = np.full(len(x), 1000.0)
    rho[centre] = 1000.0 / ratio
    nu = 0.5
    mu = rho * nu
    mass = rho * vol
    start, index = brute_force_neighbors(x, H, 0)
    nu_eff = max_effective_viscosity([1000.0, 1000.0 / ratio], [1000.0 * nu, 1000.0 * nu / ratio])
    assert nu_eff == pytest.approx(nu * (1.0 + ratio) / 2.0, rel=1e-12)

    def speed_after(dt, steps=40):
        v = np.zeros_like(x)
        v[centre, 0] = 1.0
        for _ in range(steps):
            f = np.zeros_like(x)
            viscosity_force(ks.laplacian, ks.gradient, H, 0, x, v, vol, mu, start, index, f)
            v += dt * f / mass[:, None]
        return float(np.linalg.norm(v[centre]))

    assert speed_after(0.125 * h * h / nu_eff) < 0.5
    assert speed_after(0.125 * h * h / nu) > 10.0


def test_elastic_limit_is_the_cfl_number_over_the_p_wave_speed():
    """duck_float's light duck (the scene's E, nu and rho = 100 kg/m^3, which makes the
    elastic limit bind there): dt <= cfl h / (c_p + v) with the P-wave speed
    c_p = sqrt(E (1 - nu) / ((1 + nu)(1 - 2 nu) rho)), computed here from the P-wave modulus
    directly (not from the Lame parameters), and the acoustic limit cfl h / (c + v)."""
    v = 0.7
    scene, asm, lim = limits("duck_float.toml", v_max=v)
    solids = [m for m in scene.materials if m.kind == "solid"]
    cp = max(math.sqrt(m.youngs_modulus * (1.0 - m.poisson_ratio)
                       / ((1.0 + m.poisson_ratio) * (1.0 - 2.0 * m.poisson_ratio) * m.density))
             for m in solids)
    h = 0.5 * scene.simulation.support_ratio * scene.simulation.particle_spacing
    assert lim["elastic"] == pytest.approx(scene.simulation.time_step.cfl * h / (cp + v),
                                           rel=1e-12)
    assert lim["acoustic_cfl"] == pytest.approx(scene.simulation.time_step.cfl * h
                                                / (asm.c + v), rel=1e-12)


def test_capillary_limit():
    """droplet.toml: dt <= 0.25 sqrt(rho h^3 / (2 pi sigma)) (PySPH's factor,
    docs/physics.md (Time step)), water's sigma = 0.0728 N/m."""
    scene, asm, lim = limits("droplet.toml")
    water = scene.materials[0]
    h = 0.5 * scene.simulation.support_ratio * scene.simulation.particle_spacing
    expected = 0.25 * math.sqrt(water.density * h ** 3 / (2.0 * math.pi * water.surface_tension))
    assert lim["capillary"] == pytest.approx(expected, rel=1e-12)


def test_integrator_is_symplectic_euler():
    """v is kicked first and x drifts with the new v (docs/physics.md (Time step)): a free
    fall of n steps from rest reaches x0 - g dt^2 n (n + 1) / 2, to round-off. Forward
    Euler (x with the old v) would give n (n - 1) / 2: 1e-3 m off here."""
    n, dt, g = 100, 1e-3, 9.81
    x = np.array([[0.0, 0.0, 1.0]])
    v = np.zeros((1, 3))
    m = np.array([2.0])
    f = np.array([[0.0, 0.0, -g * 2.0]])
    health = np.zeros(1, np.int8)
    clamped = np.zeros(1, np.int8)
    lo, hi = np.full(3, -10.0), np.full(3, 10.0)
    walled = np.ones((3, 2), np.bool_)
    for _ in range(n):
        integrate(dt, 0, x, v, f, m, np.zeros(1, np.int8), lo, hi, walled, 1.0, health,
                  clamped)
    assert x[0, 2] == pytest.approx(1.0 - g * dt * dt * n * (n + 1) / 2.0, abs=1e-12)
    assert v[0, 2] == pytest.approx(-g * dt * n, rel=1e-12)
    assert health[0] == 0 and clamped[0] == 0


def test_integrator_lets_fluid_leave_through_an_open_face_and_clamps_a_solid():
    """Past a face that is not a wall a fluid particle is marked as gone (health 3, not
    clamped) and a solid one is clamped (2); past a wall face both are clamped (1)."""
    lo, hi = np.zeros(3), np.ones(3)
    walled = np.zeros((3, 2), np.bool_)
    walled[2, 0] = True  # a floor container
    x = np.array([[0.5, 0.5, 0.5]] * 4)
    v = np.array([[2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, -2.0], [0.0, 0.0, -2.0]])
    kind = np.array([0, 1, 0, 1], np.int8)
    f = np.zeros((4, 3))
    health = np.zeros(4, np.int8)
    clamped = np.zeros(4, np.int8)
    integrate(0.5, 0, x, v, f, np.ones(4), kind, lo, hi, walled, 1.0, health, clamped)
    assert health.tolist() == [3, 0, 0, 0]
    assert clamped.tolist() == [0, 2, 1, 1]
    assert x[0, 0] == 1.5 and x[1, 0] == 1.0 and v[1, 0] == 0.0  # gone; held at the face
    assert x[2, 2] == 0.0 and x[3, 2] == 0.0
