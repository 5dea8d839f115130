"""Validation against analytic and experimental references (docs/validation.md
(Hydrostatic tank; Dam break; Two fluids)).

Each case runs a shipped scene at a coarser resolution (``--set``-style overrides) so it
stays short; the tolerances are the issue's. Measured figures are printed (``pytest -s``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def make_sim(name: str, overrides) -> Simulation:
    scene = load_scene(SCENES / name, overrides)
    sim = Simulation(scene, assemble(scene))
    sim.refresh_fields()
    return sim


# Martin & Moyce 1952, n^2 = 2, digitised in PySPH's db_exp_data.py
# (docs/validation.md (Dam break)): (T, Z) with T = t sqrt(2 g / a), Z = front / a.
MARTIN_MOYCE = {
    "a=1.125in": [(0.849, 1.245), (1.212, 1.443), (1.602, 1.884), (2.283, 2.689), (2.950, 3.728)],
    "a=2.25in": [(0.832, 1.217), (1.219, 1.474), (1.997, 2.292), (2.547, 2.995)],
}


#: the continuity density with delta-SPH diffusion and signed pressure
DELTA_SPH = ["physics.delta_sph={}", 'physics.pressure.negative_pressure="allow"']
DFSPH = ['physics.pressure.model="dfsph"']


@pytest.mark.slow  # 20 s of the default suite's 5 minutes
def test_dam_break_front_follows_martin_moyce(extra=(), on_step=None):
    """Front position within 15% of Martin & Moyce for T in [0.8, 3] and monotone.

    Quasi-2D slice of scenes/dam_break.toml (4 particles deep between glass walls),
    a = 0.2 m, d = a/20. Measured: errors between -9% and +13% (alpha = 0.05); with
    delta-SPH between -9% and +15%; with DFSPH between -12% and +10%. ``on_step(sim)``
    is called after every frame of 0.01 s."""
    a, g = 0.2, 9.81
    d = 0.01
    sim = make_sim("dam_break.toml", ["container.upper=[1.0, 0.04, 0.6]",
                                      "bodies[0].upper=[0.2, 0.04, 0.4]", *extra])
    scale = math.sqrt(2 * g / a)
    T, Z = [0.0], [1.0]
    s = sim.state
    for k in range(1, 33):
        sim.advance_to(k * 0.01)
        if on_step is not None:
            on_step(sim)
        T.append(sim.t * scale)
        Z.append((s.x[s.moving, 0].max() + 0.5 * d) / a)  # leading particle's far edge
    assert np.all(np.diff(Z) >= -1e-9), "front must not recede"
    worst = 0.0
    for series, pts in MARTIN_MOYCE.items():
        for te, ze in pts:
            zs = float(np.interp(te, T, Z))
            err = (zs - ze) / ze
            print(f"{series} T={te:.3f} Z_exp={ze:.3f} Z_sph={zs:.3f} err={err:+.3f}")
            worst = max(worst, abs(err))
    assert worst <= 0.15, f"worst front error {worst:.3f} > 15%"


def _interface_run(model: str):
    d = 0.02
    sim = make_sim("two_fluids.toml", [
        f"simulation.particle_spacing={d}", f'simulation.density_model="{model}"',
        "container.upper=[0.2, 0.08, 0.32]", "bodies[0].upper=[0.2, 0.08, 0.15]",
        "bodies[1].upper=[0.2, 0.08, 0.3]"])
    s = sim.state
    nb = s.n_boundary
    light = nb + np.nonzero(s.body[nb:] == 1)[0]
    z0 = s.x[light, 2].min()
    # the light fluid's lowest layer, by id: storage is renumbered at every frame start
    bottom_ids = s.id[light[np.abs(s.x[light, 2] - z0) < 1e-9]]
    z_bottom0 = s.x[light, 2][np.abs(s.x[light, 2] - z0) < 1e-9].mean()
    vmax, vrms, shift = 0.0, 0.0, 0.0
    for k in range(1, 21):
        sim.advance_to(0.05 * k)
        light = nb + np.nonzero(s.body[nb:] == 1)[0]
        bottom = nb + s.id_order()[bottom_ids]
        speed = np.linalg.norm(s.v[light], axis=1)
        vmax = max(vmax, float(speed.max()))
        vrms = max(vrms, float(np.sqrt(np.mean(speed ** 2))))
        shift = max(shift, abs(float(s.x[bottom, 2].mean()) - z_bottom0))
    return vmax, vrms, shift / d


@pytest.mark.slow  # 15 s of the default suite's 5 minutes
def test_two_fluids_interface_number_density_vs_standard():
    """1:10 layered fluids at rest (docs/validation.md (Two fluids)). With Eq. (5) the interface
    stays put and speeds stay small; with Eq. (1) the light particles at the interface read
    a smeared density and the spurious pressure drives strong motion.

    Measured (d = 0.02 m, 1 s): see the printed line; with Eq. (5) the fastest light particle
    reached 0.36-0.49 m/s in different builds and the interface layer moved < 0.1 d; with
    Eq. (1) the fastest reached 22-26 m/s and the layers mixed (shift ~5 d)."""
    v5, rms5, shift5 = _interface_run("number_density")
    v1, rms1, shift1 = _interface_run("standard")
    print(f"Eq.(5): max speed {v5:.3f} m/s, rms {rms5:.4f} m/s, interface shift {shift5:.3f} d; "
          f"Eq.(1): max speed {v1:.3f} m/s, rms {rms1:.4f} m/s, interface shift {shift1:.3f} d")
    # the rms speed of the light fluid (largest over the run) is the robust figure; the
    # fastest single particle is printed for scale but swings from run to run
    assert rms5 < 0.25  # measured 0.12 m/s: about 7% of the free-fall speed sqrt(2 g 0.15 m)
    assert shift5 < 0.25
    assert rms1 > 10 * rms5
    assert shift1 > 2 * shift5


@pytest.mark.slow
def test_hydrostatic_tank_pressure(extra=()):
    """After the gravity ramp and settling, the time-averaged pressure is within 5% of
    rho0 g depth (relative to rho0 g H_w) over the middle 80% of the depth.

    scenes/hydrostatic_tank.toml at d = 0.0125 m (24 layers deep); averaged over
    t = 2.5 .. 3.5 s. Measured: +2.8% (bottom bin) to +0.2% (top bin); with delta-SPH
    +3.4% to +0.2%; with DFSPH -3.1% to +0.3%. At d = 0.02 m
    (15 layers) the errors reach 2.7-4.6% depending on when the initial lattice collapses
    into a disordered packing, too close to the bound for a test."""
    rho0, g, Hw = 1000.0, 9.81, 0.3
    sim = make_sim("hydrostatic_tank.toml", ["simulation.particle_spacing=0.0125", *extra])
    s = sim.state
    edges = np.linspace(0.1 * Hw, 0.9 * Hw, 9)
    sums = np.zeros((len(edges) - 1, 2))
    samples = 0
    t = 0.0
    while t < 3.5 - 1e-9:
        t = round(t + 0.05, 10)
        sim.advance_to(t)
        if t < 2.5 - 1e-9:
            continue
        z = s.x[s.moving, 2]
        p = s.pressure[s.moving]
        for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            sel = (z >= lo) & (z < hi)
            sums[b] += [p[sel].mean(), rho0 * g * (Hw - z[sel].mean())]
        samples += 1
    mean = sums / samples
    err = (mean[:, 0] - mean[:, 1]) / (rho0 * g * Hw)
    print("hydrostatic errors by depth bin (bottom first):", np.round(err, 4))
    assert np.all(np.abs(err) < 0.05)
    assert np.all(np.isfinite(s.x[s.moving]))


@pytest.mark.slow
def test_hydrostatic_tank_pressure_with_delta_sph():
    """The same tank and tolerance with the continuity density (physics/density_delta_sph.py)."""
    test_hydrostatic_tank_pressure(DELTA_SPH)


@pytest.mark.slow
def test_hydrostatic_tank_pressure_with_dfsph():
    """The same tank and tolerance with the implicit pressure (physics/pressure_dfsph.py),
    at its default tolerances."""
    test_hydrostatic_tank_pressure(DFSPH)


@pytest.mark.slow
def test_dam_break_with_dfsph():
    """The same dam break and tolerance with the implicit pressure; every step's
    constant-density solve ends within its tolerance, and the summed density at the start
    of every step is within the 1% that WCSPH's speed of sound is chosen for (measured:
    at most 0.083% mean compression, 8 times the solve's 0.01%: the linear prediction)."""
    solve_errors, compression = [], []

    def record(sim):
        for p in sim.passes:
            if p.name == "density_solve":
                solve_errors.extend(p.errors)
                p.errors.clear()
            if p.name == "divergence_solve":
                compression.extend(p.compression)
                p.compression.clear()

    test_dam_break_front_follows_martin_moyce(DFSPH, on_step=record)
    assert len(solve_errors) > 100
    assert max(solve_errors) <= 1e-4  # physics.pressure.density_tolerance's default
    assert max(compression) < 0.01


@pytest.mark.slow
def test_dam_break_with_delta_sph():
    """The same dam break and tolerance with the continuity density."""
    test_dam_break_front_follows_martin_moyce(DELTA_SPH)
