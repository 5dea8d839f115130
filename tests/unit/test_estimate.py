"""The wall-time estimate of ``sphsolid validate --estimate`` (sphsolid/estimate.py): its
particle-steps against a count by hand, and its calibration block. How close the
estimate comes to real runs is measured by ``benchmarks/estimate.py``, not here."""
from __future__ import annotations

import math
from pathlib import Path

import numba
import pytest

from sphsolid import estimate as E
from sphsolid.assemble import assemble
from sphsolid.scene import load_scene

SCENES = Path(__file__).resolve().parents[2] / "scenes"


@pytest.fixture(autouse=True)
def keep_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_particle_steps_of_bodies_alone_are_particles_times_steps():
    scene = load_scene(SCENES / "hydrostatic_tank.toml")
    asm = assemble(scene, SCENES / "hydrostatic_tank.toml")
    work, steps = E.particle_steps(scene, asm, 1e-3)
    assert steps == math.ceil(scene.simulation.end_time / 1e-3)
    assert work == pytest.approx((asm.state.n - asm.state.n_boundary) * steps, rel=1e-12)


def test_particle_steps_count_an_emitter_s_layers_as_they_fall_due():
    """duck_stream's tap: a layer of the disc every d / speed from t = 0, up to its budget
    (6,700 particles): the time average of duck + emitted water, by hand."""
    path = SCENES / "duck_stream.toml"
    scene = load_scene(path)
    asm = assemble(scene, path)
    (tap,) = asm.emitters
    per_layer, period, budget = len(tap.disc), tap.period, tap.spec.max_particles
    end = scene.simulation.end_time
    t_full = (budget / per_layer) * period  # the budget is spent by then
    # time average of min(budget, per_layer (floor(t / period) + 1)) over [0, end]:
    # the staircase averages to a ramp plus half a layer, then the budget
    ramp = per_layer * (t_full / period / 2.0 + 0.5) * t_full / end
    expected = (asm.state.n - asm.state.n_boundary) + ramp + budget * (end - t_full) / end
    work, steps = E.particle_steps(scene, asm, 1e-3)
    assert work / steps == pytest.approx(expected, rel=0.01)


def test_the_calibration_block_is_the_scene_s_fluid_with_its_physics():
    scene = load_scene(SCENES / "duck_stream.toml")
    data = E.calibration_scene(scene)
    (body,) = data["bodies"]
    assert body["material"] == "water" and "emitters" not in data
    assert data["physics"] == E.calibration_scene(scene)["physics"]
    assert set(data["physics"]) == {k for k in ("pressure", "viscosity",
                                                "artificial_viscosity", "elasticity",
                                                "surface_tension", "particle_shifting")
                                    if getattr(scene.physics, k) is not None}
    cost, moving = E.seconds_per_particle_step(scene, 1)
    assert moving == E.CALIBRATION_SIDE ** 3 and 0.0 < cost < 1e-3
