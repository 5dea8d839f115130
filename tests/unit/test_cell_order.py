"""Fluid particles renumbered in cell order at every frame start (``Simulation.cell_order``).

A storage optimisation must not be physics: the same run with and without it agrees to
round-off (the sums over neighbours change order, nothing else), solids keep their slots
(their rest configuration is indexed by slot), every moving particle keeps its id, and
the frames list particles by id whatever the storage order. Resumed runs and thread
counts: ``test_resume.py`` and ``test_determinism.py`` run with it on (the default).
"""
from __future__ import annotations

import meshio
import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.cli import main
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation, frame_times
from sphsolid.state import Kind

# A 1 m/s jet (an emitter: new particles are appended in nozzle order) falls on an elastic
# block on a floor and splashes sideways: by 0.3 s the water is stored far from cell order.
JET = """
[simulation]
end_time = {end}
fps = 50
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]
cell_order = {order}

[output]
particles = true

[container]
type = "floor"
lower = [-0.16, -0.16, 0.0]
upper = [0.16, 0.16, 0.32]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-6

[[materials]]
name = "jelly"
kind = "solid"
density = 2000.0
youngs_modulus = 2.0e5

[[bodies]]
name = "block"
material = "jelly"
shape = "box"
lower = [-0.06, -0.06, 0.0]
upper = [0.06, 0.06, 0.06]

[[emitters]]
name = "tap"
material = "water"
center = [0.0, 0.0, 0.14]
radius = 0.05
speed = 1.0
max_particles = 600

[physics.pressure]
eos = "linear"

[physics.artificial_viscosity]
alpha = 0.05

[physics.elasticity]
"""


FRAMES = 15  # 0.3 s at 50 fps: a 21-site disc, about 15 periods emitted


def scene_file(tmp_path, order: bool, end: float = 0.3):
    p = tmp_path / f"jet_{order}.toml"
    p.write_text(JET.format(end=end, order="true" if order else "false"), encoding="utf-8")
    return p


def simulate(path, frames: int, seen=None):
    """Run ``frames`` frames in process; ``seen`` collects each frame's positions by id."""
    scene = load_scene(path)
    asm = assemble(scene, path)
    sim = Simulation(scene, asm)
    sim.refresh_fields()
    times = frame_times(scene.simulation.end_time, scene.simulation.fps)
    if seen is not None:
        seen.append(by_id(sim, "x"))
    for k in range(1, frames + 1):
        sim.advance_to(times[k])
        if seen is not None:
            seen.append(by_id(sim, "x"))
    return sim


def by_id(sim, field):
    s = sim.state
    return getattr(s, field)[s.moving][s.id_order()]


def test_fluid_is_renumbered_in_cell_order_and_solids_keep_their_slots(tmp_path):
    sim = simulate(scene_file(tmp_path, True), FRAMES)
    s = sim.state
    nb = s.n_boundary
    m = s.n - nb
    ids = s.id[nb:]
    # unique ids, none lost but the water that left through the open sides (outflow)
    assert len(np.unique(ids)) == m and ids.max() < s.next_id == 108 + sim.asm.emitters[0].emitted
    assert sim.asm.emitters[0].emitted > 21 * 14  # the nozzle emitted through the frames
    solid = s.kind[nb:] == Kind.SOLID
    # the 6 x 6 x 3 block, and the water emitted
    assert solid.sum() == 108 and m + sim.outflow_count == 108 + sim.asm.emitters[0].emitted
    # solids (sampled first) keep slot = id; the water is not in emission order any more
    assert np.array_equal(ids[solid], np.flatnonzero(solid))
    fluid = ~solid
    assert not np.all(np.diff(ids[fluid]) > 0)
    # renumbering leaves the fluid in cell order; it moves only fluid slots
    before = {k: getattr(s, k).copy() for k in ("x", "v", "id", "kind", "mass")}
    sim.cell_order()
    keys = sim.cells.cell_keys(s.x[nb:][fluid])
    assert np.all(np.diff(keys) >= 0)
    assert np.array_equal(s.kind, before["kind"])
    assert np.array_equal(s.x[nb:][solid], before["x"][nb:][solid])
    # the same particles, each with its own position, velocity and mass
    for k in ("x", "v", "mass"):
        a = before[k][nb:][np.argsort(before["id"][nb:])]
        assert np.array_equal(a, by_id(sim, k))


def test_results_do_not_depend_on_the_storage_order(tmp_path):
    # The runs differ only in the order of the neighbour sums, and the jet's impact on the
    # block amplifies round-off about tenfold per frame from frame 4 on (measured, largest
    # position difference: 3e-17 m at frame 4, 5e-14 m at 8, 2e-9 m at 11, 1 mm at 15, a
    # chaotic flow). At frame 8, before that growth matters, they agree to 1e-9 m (d is
    # 0.02 m); a wrong permutation (a field left behind, a solid moved) is off by far more.
    frames = 8
    on = simulate(scene_file(tmp_path, True), frames)
    off = simulate(scene_file(tmp_path, False), frames)
    nb = on.state.n_boundary
    assert on.steps == off.steps and on.state.n == off.state.n
    assert np.array_equal(np.sort(on.state.id[nb:]), np.sort(off.state.id[nb:]))
    assert np.all(np.diff(off.state.id[nb:]) > 0)  # in id order (outflow keeps the order)
    assert not np.all(np.diff(on.state.id[nb:]) > 0)  # renumbered
    dx = np.abs(by_id(on, "x") - by_id(off, "x")).max()
    dv = np.abs(by_id(on, "v") - by_id(off, "v")).max()
    assert dx < 1e-9, dx
    assert dv < 1e-6, dv
    assert np.abs(by_id(on, "v")).max() > 1.0  # the jet is falling and spreading


def test_frames_list_particles_by_id(tmp_path):
    p = scene_file(tmp_path, True)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--quiet"]) == 0
    seen = []
    sim = simulate(p, FRAMES, seen)  # the same run in process, positions by id per frame
    s = sim.state
    nb = s.n_boundary
    assert not np.all(np.diff(s.id[nb:]) > 0)  # stored out of id order
    last = meshio.read(out / "particles" / f"frame_{FRAMES:05d}.vtu")
    assert np.array_equal(last.point_data["velocity"], by_id(sim, "v").astype(np.float32))
    # every frame's rows are sorted by id (a particle that left is gone from the later
    # frames), each at the position the simulation gave it
    for k in range(FRAMES + 1):
        m = meshio.read(out / "particles" / f"frame_{k:05d}.vtu")
        assert np.all(np.diff(m.point_data["id"]) > 0)
        assert np.array_equal(m.points, seen[k].astype(np.float32))


@pytest.mark.parametrize("order", [True, False])
def test_cell_order_is_a_scene_choice(tmp_path, order):
    scene = load_scene(scene_file(tmp_path, order))
    assert scene.simulation.cell_order is order
