"""Periodic boundaries (``container.periodic``, neighbors/periodic.py): the neighbour lists
are the nearest-image pairs, a lattice that wraps around is the same everywhere, the
integrator brings a particle that leaves back in through the opposite face, and the scene
loader refuses a periodic axis that conflicts with the rest of the scene."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from sphsolid import api
from sphsolid.kernels import period_box
from sphsolid.neighbors import PeriodicCellList, brute_force_neighbors
from sphsolid.scene import SceneError

LO = np.array([0.0, 0.0, 0.0])
HI = np.array([0.3, 0.2, 0.25])


def _rows(start, index, q):
    return sorted(int(j) for j in index[start[q]:start[q + 1]])


@pytest.mark.parametrize("axes", [(0,), (0, 1), (0, 1, 2), (2,)])
def test_lists_are_the_nearest_image_pairs(axes):
    """Every pair closer than H through any periodic face, and no other: against brute
    force on the nearest image, with wall-like non-query points in front."""
    rng = np.random.default_rng(len(axes))
    H = 0.05
    x = LO + rng.random((1500, 3)) * (HI - LO)
    first = 200  # points 0..199 are neighbours but not queries (walls)
    cl = PeriodicCellList(LO - H, HI + H, H, LO, HI, axes)
    start, index = cl.build(x, first)
    b_start, b_index = brute_force_neighbors(x, H, first, period_box(LO, HI, axes))
    assert cl.images > 0
    assert len(start) == len(b_start)
    for q in range(len(start) - 1):
        assert _rows(start, index, q) == _rows(b_start, b_index, q)


def test_lists_do_not_depend_on_the_thread_count():
    rng = np.random.default_rng(7)
    x = LO + rng.random((800, 3)) * (HI - LO)
    n = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = [np.array(v) for v in PeriodicCellList(LO, HI, 0.05, LO, HI, (0, 1)).build(x, 0)]
        numba.set_num_threads(n)
        b = PeriodicCellList(LO, HI, 0.05, LO, HI, (0, 1)).build(x, 0)
    finally:
        numba.set_num_threads(n)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def _periodic_scene(tmp_path, body_upper="[0.2, 0.2, 0.2]", extra=""):
    p = tmp_path / "box.toml"
    p.write_text(f"""
[simulation]
end_time = 0.05
particle_spacing = 0.02
gravity = [0.0, 0.0, 0.0]

[container]
type = "none"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]
periodic = ["x", "y", "z"]

[[materials]]
name = "water"
kind = "fluid"
density = 1000.0
kinematic_viscosity = 1e-3

[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = {body_upper}

[physics.pressure]
speed_of_sound = 5.0
negative_pressure = "allow"

[physics.viscosity]

[physics.artificial_viscosity]
{extra}""")
    return p


def test_a_lattice_that_wraps_around_is_uniform(tmp_path):
    """A periodic box filled with the lattice: no particle is at an edge, so every one has
    the rest density, zero pressure and no force (to round-off)."""
    sim = api.simulation(_periodic_scene(tmp_path))
    s = sim.state
    m = s.moving
    np.testing.assert_allclose(s.density[m], 1000.0, rtol=1e-12)
    sim.t_next_frame = 1.0
    sim.step()
    assert np.abs(s.force[m]).max() < 1e-9 * s.mass[m].max() * 9.81
    np.testing.assert_allclose(s.density[m], 1000.0, rtol=1e-12)


def test_flow_through_the_faces_conserves_momentum_and_stays_inside(tmp_path):
    """Random velocities of 0.5 m/s in a fully periodic box: particles cross every face
    and come back in through the opposite one, and the pair forces, all antisymmetric
    across the faces too, keep the total momentum to round-off (1e-12 of |m v| summed)."""
    sim = api.simulation(_periodic_scene(tmp_path))
    s = sim.state
    m = s.moving
    rng = np.random.default_rng(3)
    s.v[m] = rng.normal(0.0, 0.5, (s.n - s.n_boundary, 3))
    p0 = (s.mass[m][:, None] * s.v[m]).sum(axis=0)
    scale = float((s.mass[m] * np.linalg.norm(s.v[m], axis=1)).sum())
    x0 = s.x[m].copy()
    sim.advance_to(0.05)
    p1 = (s.mass[m][:, None] * s.v[m]).sum(axis=0)
    assert np.abs(p1 - p0).max() < 1e-12 * scale
    x = s.x[m]
    assert np.all((x >= 0.0) & (x <= 0.2))
    # the particles did move across the faces: some moved by more than half the box
    # (wrapped), and none was clamped
    assert np.any(np.abs(x - x0) > 0.1)
    assert sim.ctx.clamp_count == 0


@pytest.mark.parametrize("sets, key, words", [
    (['container.type="box"'], "container.periodic", "walls on every face"),
    (['container.type="floor"'], "container.periodic", "z is the floor's axis"),
    (['container.periodic=["x", "w"]'], "container.periodic", "is not an axis"),
    (['container.periodic=["x", "x"]'], "container.periodic", "listed twice"),
    (["container.upper=[0.21, 0.2, 0.2]", "bodies[0].upper=[0.21, 0.2, 0.2]"],
     "container.upper", "whole number of particle spacings"),
    (["container.upper=[0.06, 0.2, 0.2]", "bodies[0].upper=[0.06, 0.2, 0.2]",
      "simulation.particle_spacing=0.02", "simulation.support_ratio=2.0"],
     "container.upper", "twice the support radius"),
    (["simulation.gravity=[0.0, 0.0, -9.81]"], "simulation.gravity", "without end"),
])
def test_conflicting_periodic_axes_are_refused(tmp_path, sets, key, words):
    with pytest.raises(SceneError) as exc:
        api.load_scene(_periodic_scene(tmp_path), sets)
    assert exc.value.key == key and words in str(exc.value)


def test_emitters_and_surface_tension_are_refused_in_a_periodic_domain(tmp_path):
    p = _periodic_scene(tmp_path)
    text = p.read_text()
    (tmp_path / "em.toml").write_text(text + """
[[emitters]]
name = "tap"
material = "water"
center = [0.1, 0.1, 0.1]
direction = [0.0, 0.0, 1.0]
radius = 0.02
speed = 0.5
max_particles = 100
""")
    with pytest.raises(SceneError) as exc:
        api.load_scene(tmp_path / "em.toml")
    assert exc.value.key == "container.periodic" and "emitters" in str(exc.value)
    (tmp_path / "st.toml").write_text(text.replace(
        "kinematic_viscosity = 1e-3", "kinematic_viscosity = 1e-3\nsurface_tension = 0.07")
        + "\n[physics.surface_tension]\n")
    with pytest.raises(SceneError) as exc:
        api.load_scene(tmp_path / "st.toml")
    assert exc.value.key == "container.periodic" and "surface tension" in str(exc.value)


def test_a_floor_wall_continues_through_the_periodic_faces(tmp_path):
    """A floor periodic in x and y: its sheets span the period exactly, and every wall
    particle has the same Akinci volume, at the periodic faces as in the middle."""
    p = _periodic_scene(tmp_path)
    sim = api.simulation(p, ['container.type="floor"', 'container.periodic=["x", "y"]',
                             "simulation.gravity=[0.0, 0.0, -9.81]",
                             "container.upper=[0.2, 0.2, 0.4]"])
    s = sim.state
    nb = s.n_boundary
    assert nb == 2 * 10 * 10  # two sheets of 10 x 10, none past the sides
    xb = s.x[:nb]
    assert xb[:, 0].min() > 0.0 and xb[:, 0].max() < 0.2
    vb = s.volume[:nb]
    np.testing.assert_allclose(vb[xb[:, 2] > -0.02], vb[xb[:, 2] > -0.02][0], rtol=1e-12)
    np.testing.assert_allclose(vb[xb[:, 2] < -0.02], vb[xb[:, 2] < -0.02][0], rtol=1e-12)
    # the first fluid layer above the floor has its rest density everywhere along it
    m = s.moving
    first = np.abs(s.x[m][:, 2] - 0.01) < 1e-9
    np.testing.assert_allclose(s.density[m][first], s.density[m][first][0], rtol=1e-12)
