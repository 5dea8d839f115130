"""The transport-velocity formulation (physics/transport_velocity_adami2013.py): on a
lattice it moves nothing; it pushes a particle away from a crowded neighbour; its shift
and its momentum term conserve linear momentum (a periodic box, round-off); a solid keeps
its particles; a run with it resumes bit for bit (v~ - v is in the checkpoint)."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from sphsolid import api
from sphsolid.cli import main
from sphsolid.scene import SceneError

SCENE = """
[simulation]
end_time = 0.04
fps = 50
particle_spacing = 0.02
support_ratio = 3.0
gravity = [0.0, 0.0, 0.0]

[container]
type = "none"
lower = [0.0, 0.0, 0.0]
upper = [0.24, 0.24, 0.2]
periodic = ["x", "y", "z"]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1e-3

[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.24, 0.24, 0.2]

[physics.pressure]
speed_of_sound = 5.0
negative_pressure = "allow"

[physics.viscosity]

[physics.transport_velocity]
"""


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "tv.toml"
    p.write_text(SCENE)
    return p


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def test_a_lattice_is_left_where_it_is(scene):
    sim = api.simulation(scene)
    s = sim.state
    x0 = s.x.copy()
    sim.t_next_frame = 1.0
    for _ in range(3):
        sim.step()
    np.testing.assert_allclose(s.x, x0, rtol=0, atol=1e-12)
    assert np.abs(s.shift_v).max() < 1e-12


def test_a_crowded_particle_is_pushed_away(scene):
    """One particle moved 0.2 d toward its +x neighbour: the background pressure's push
    moves it back toward -x, and no velocity comes of it (v~ - v only)."""
    sim = api.simulation(scene)
    s = sim.state
    m = s.moving
    i = s.n_boundary + int(np.argmin(np.linalg.norm(s.x[m] - [0.11, 0.11, 0.11], axis=1)))
    s.x[i, 0] += 0.004
    sim.cells.invalidate()
    sim.refresh_fields()
    x_before = s.x[i, 0]
    sim.t_next_frame = 1.0
    sim.step()
    assert s.shift_v[i, 0] < 0.0
    assert s.x[i, 0] < x_before + sim.dt * s.v[i, 0] - 0.5 * sim.dt * abs(s.shift_v[i, 0])


def test_momentum_is_conserved(scene):
    sim = api.simulation(scene)
    s = sim.state
    m = s.moving
    rng = np.random.default_rng(11)
    s.v[m] = rng.normal(0.0, 0.3, (s.n - s.n_boundary, 3))
    p0 = (s.mass[m][:, None] * s.v[m]).sum(axis=0)
    scale = float((s.mass[m] * np.linalg.norm(s.v[m], axis=1)).sum())
    sim.advance_to(0.04)
    assert np.abs(s.shift_v[m]).max() > 0.0  # it did act: the flow disorders the lattice
    p1 = (s.mass[m][:, None] * s.v[m]).sum(axis=0)
    assert np.abs(p1 - p0).max() < 1e-12 * scale
    # the shift after the integration never leaves a particle outside the period
    assert np.all((s.x[m] >= 0.0) & (s.x[m] < np.array([0.24, 0.24, 0.2])))


def test_it_cannot_be_combined_with_particle_shifting(scene):
    with pytest.raises(SceneError) as exc:
        api.load_scene(scene, ["physics.particle_shifting.coefficient=0.1"])
    assert exc.value.key == "physics.transport_velocity"


def test_a_run_with_it_resumes_bit_for_bit(scene, tmp_path):
    """Stopped at frame 1 and resumed: the same last frame as the run never stopped."""
    a, b = tmp_path / "a", tmp_path / "b"
    # a slab that fills 0.12 of the 0.2 m period in z: its faces are free, the background
    # pressure pushes them apart and the shift acts on every step
    sets = ["--set", "bodies[0].upper=[0.24, 0.24, 0.12]", "--threads", "1", "--quiet"]
    assert main(["run", str(scene), "--out", str(a), *sets]) == 0
    assert main(["run", str(scene), "--out", str(b), *sets,
                 "--set", "simulation.end_time=0.02"]) == 0
    assert main(["run", str(scene), "--out", str(b), *sets, "--resume"]) == 0
    fa = list(api.read_frames(a))[-1]
    fb = list(api.read_frames(b))[-1]
    np.testing.assert_array_equal(fa.x, fb.x)
    np.testing.assert_array_equal(fa.v, fb.v)
    f0 = list(api.read_frames(a))[0]
    assert np.abs(fa.x - f0.x).max() > 1e-4  # the slab did move
