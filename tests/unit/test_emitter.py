"""The nozzle emitter: layers of a disc at the set speed and rate, up to the budget, with
particle storage that grows without recompiling any pass."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sphsolid.assemble import assemble
from sphsolid.physics.density import _density_rows
from sphsolid.physics.pressure_wcsph import _pressure_force
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "duck_stream.toml"


def test_emitter_rate_budget_and_no_recompilation():
    d = 0.02
    scene = load_scene(SCENE, [f"simulation.particle_spacing={d}", "emitters[0].max_particles=200"])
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
