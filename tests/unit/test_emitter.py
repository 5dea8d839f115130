"""The nozzle emitter: both patterns' rates and budgets (the staggered one's mass flux
rho0 pi R^2 v exactly), the staggered pattern's spacing, its divergence-free exit velocity
and its inflow buffer, and particle storage that grows without recompiling any pass."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sphsolid.assemble import assemble
from sphsolid.emitter import Emitter
from sphsolid.physics.density import _density_rows
from sphsolid.physics.pressure_wcsph import _pressure_force
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "duck_stream.toml"


def test_layered_emitter_rate_budget_and_no_recompilation():
    d = 0.02
    scene = load_scene(SCENE, [f"simulation.particle_spacing={d}", "emitters[0].max_particles=200",
                               "emitters[0].pattern=layers"])
    sim = Simulation(scene, assemble(scene, SCENE))
    sim.refresh_fields()
    em = sim.asm.emitters[0]
    s = sim.state
    n0 = s.n
    sim.advance_to(0.05)
    signatures = (len(_density_rows.signatures), len(_pressure_force.signatures))
    counts = []
    for k in range(2, 21):
        sim.advance_to(0.05 * k)
        counts.append(s.n - n0 + sim.outflow_count)  # the water that left counted too
    # one disc layer per d / speed seconds (speed 1 m/s), the first at t = 0; the layer due
    # exactly at a frame time leaves at the start of the next step
    layers = np.ceil(0.05 * np.arange(2, 21) / (d / 1.0) - 1e-6)
    expected = np.minimum(layers * len(em.disc), (200 // len(em.disc)) * len(em.disc))
    assert np.array_equal(counts, expected.astype(int))
    assert s.n - n0 + sim.outflow_count == em.emitted <= 200
    # emitted particles move at the jet speed when they appear: every new particle's
    # velocity was set to -1 m/s in z, then gravity and the fluid act on it
    jet = s.body[s.moving] == 1
    assert jet.sum() + sim.outflow_count == em.emitted
    # growing the particle storage never recompiled a pass (same array types)
    assert (len(_density_rows.signatures), len(_pressure_force.signatures)) == signatures
    assert s.capacity >= s.n
    assert np.all(np.isfinite(s.x[s.moving]))


def _emitter(d=0.01, radius=0.03, speed=1.0, direction=(0.0, 0.0, -1.0),
             gravity=(0.0, 0.0, -9.81), budget=10**6, pattern="staggered"):
    scene = load_scene(SCENE, [f"simulation.particle_spacing={d}",
                               f"emitters[0].radius={radius}", f"emitters[0].speed={speed}",
                               f"emitters[0].direction={list(direction)}",
                               f"emitters[0].max_particles={budget}",
                               f"emitters[0].pattern={pattern}"])
    water = scene.materials[0]
    return Emitter(scene.emitters[0], 1, (0, water), d, 1.0 / d ** 3 * 1.0003, gravity,
                   0.0, 2.0 * d)


def test_staggered_mass_flux_is_rho_pi_r2_v_exactly():
    """Over whole periods the emitted mass is rho0 pi R^2 v t to round-off, for disc
    radii whose lattice site count is above and below pi R^2 / d^2 (29 sites against
    28.27 at R = 3 d; 49 against 50.27 at R = 4 d)."""
    for radius, speed in ((0.03, 1.0), (0.04, 2.5), (0.0123, 0.7)):
        e = _emitter(radius=radius, speed=speed)
        n = len(e.disc)
        te = e.slot_times(np.arange(50 * n))
        for periods in (1, 7, 40):
            count = int(np.sum(te < e.spec.start + periods * e.period))
            assert count == periods * n
            flux = count * e.mass / (periods * e.period)
            assert abs(flux / (1000.0 * np.pi * radius ** 2 * speed) - 1.0) < 1e-12
            # appended in one batch per period: at the period's end, every particle that
            # has left by then, and none before it
            t = e.spec.start + periods * e.period
            assert len(e.due(t + 1e-9)) == np.sum(te <= t + 1e-9)
            assert len(e.due(t - 1e-9)) == (periods - 1) * n + 1  # the centre leaves first


def test_staggered_budget_is_exact_and_layers_budget_whole_layers():
    e = _emitter(budget=100)
    assert len(e.due(10.0)) == 100
    layered = _emitter(budget=100, pattern="layers")
    assert len(layered.due(10.0)) == (100 // len(layered.disc)) * len(layered.disc)


def test_staggered_pattern_has_no_two_particles_closer_than_d():
    """The sites leave at fractions of the period spread by the R2 sequence: as they
    cross the exit, no two particles (in the disc, or one and the next period's) are
    closer than the spacing d, and no two neighbours leave at the same time."""
    d = 0.01
    e = _emitter(d=d)
    n = len(e.disc)
    slots = np.arange(3 * n)
    te = e.slot_times(slots)
    sites = e.order[slots % n]
    # positions at the time the last slot exits, moving at the jet speed (no gravity)
    x = e.disc[sites] + (te[-1] - te)[:, None] * e.spec.speed * e.direction
    gap = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(len(x))
    assert gap.min() > 0.999 * d
    lateral = np.linalg.norm(e.disc[:, None] - e.disc[None], axis=2)
    phase = np.empty(n)
    phase[e.order] = e.fraction
    near = (lateral > 0) & (lateral < 1.5 * d)   # rows, columns and diagonals
    dphi = np.abs(phase[:, None] - phase[None])
    assert np.minimum(dphi, 1 - dphi)[near].min() > 0.18


def test_exit_velocity_is_divergence_free():
    """u = v e - k r_perp with k = g_s / (2 v): the inflow's divergence -2 k cancels the
    axial stretching dw/ds = g_s / v. A jet along gravity thins, one against it widens,
    a horizontal one neither."""
    for direction, g_s in (((0, 0, -1), 9.81), ((0, 0, 1), -9.81), ((1, 0, 0), 0.0),
                           ((0, 0.6, -0.8), 0.8 * 9.81)):
        e = _emitter(speed=2.0, direction=direction)
        sites = np.arange(len(e.disc))
        u = e.velocities(sites, 0.0)
        axial = u @ e.direction
        assert np.allclose(axial, 2.0, atol=1e-12)
        perp = u - axial[:, None] * e.direction
        k = -np.sum(perp * e.offset_r) / np.sum(e.offset_r * e.offset_r)
        assert abs(k - g_s / (2 * 2.0)) < 1e-12
        assert np.allclose(perp, -k * e.offset_r, atol=1e-12)


def test_buffer_particles_keep_the_steady_jet_velocity():
    """Over the first H past the exit a particle moves with the steady jet's velocity
    w(s) e - (g_s / 2 w(s)) r_perp, whatever the fluid around it does."""
    d = 0.02
    scene = load_scene(SCENE, [f"simulation.particle_spacing={d}"])
    sim = Simulation(scene, assemble(scene, SCENE))
    sim.refresh_fields()
    e = sim.asm.emitters[0]
    assert e.buffer == sim.asm.H
    sim.advance_to(0.2)
    s = sim.state
    n = s.n
    jet = np.flatnonzero(s.body[:n] == e.body_id)
    rel = s.x[jet] - e.centre
    axial = rel @ e.direction
    inside = (axial >= 0) & (axial < e.buffer)
    assert inside.sum() >= 3  # (between batches the buffer is partly refilled)
    # the velocity was reset at the start of the step and one step's acceleration added
    perp = rel[inside] - axial[inside, None] * e.direction
    g_s = 9.81
    w = np.sqrt(1.0 + 2 * g_s * axial[inside])
    want = w[:, None] * e.direction - (0.5 * g_s / w)[:, None] * perp
    assert np.abs(s.v[jet[inside]] - want).max() < 0.05 * e.spec.speed
    # and no particle went back up out of the nozzle
    assert axial.min() >= -1e-9
