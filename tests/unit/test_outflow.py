"""Outflow: fluid that leaves a ``floor`` or ``none`` container through a face that is not
a wall is removed from the run and counted (run.json ``outflow``, frames[].outflow); a
solid there is clamped (frames[].clamped_open), and walls keep their safety net.

Tolerances: the counts are exact (integers): moving particles + outflow == particles at
t = 0 + emitted, in every frame; the solid keeps every particle in every frame.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.cli import main
from sphsolid.errors import ExitCode
from sphsolid.io.frames import read_vtu
from sphsolid.scene import dump_scene, load_scene
from sphsolid.simulation import Run, Simulation
from sphsolid.state import FIELDS, Kind, ParticleState

# 3 x 4 x 4 = 48 water particles at 1 m/s towards the x = 0.2 m face, in zero gravity and
# a container with no walls: every particle leaves within 0.08 s.
DRIFT = """
[simulation]
end_time = 0.2
fps = 20
particle_spacing = 0.02
gravity = [0.0, 0.0, 0.0]

[container]
type = "none"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]

[[materials]]
name = "water"
density = 1000.0

[[bodies]]
name = "blob"
material = "water"
shape = "box"
lower = [0.12, 0.06, 0.06]
upper = [0.18, 0.14, 0.14]
velocity = [1.0, 0.0, 0.0]

[physics.pressure]
speed_of_sound = 10.0
"""

# A floor container: a pool listed before a jelly block (so the solid sits after fluid in
# the scene's order) that slides at 1 m/s into the x = 0.3 m side, and a jet aimed out
# through the x = 0 side. The pool spreads out of the sides, the jet leaves, the jelly
# stays whole, held at the side by the clamp.
MIXED = """
[simulation]
end_time = 0.2
fps = 25
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "floor"
lower = [0.0, 0.0, 0.0]
upper = [0.3, 0.2, 0.3]

[[materials]]
name = "water"
density = 1000.0

[[materials]]
name = "jelly"
kind = "solid"
density = 1500.0
youngs_modulus = 2.0e5

[[bodies]]
name = "pool"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.3, 0.2, 0.04]

[[bodies]]
name = "block"
material = "jelly"
shape = "box"
lower = [0.2, 0.06, 0.08]
upper = [0.26, 0.12, 0.14]
velocity = [1.0, 0.0, 0.0]

[[emitters]]
name = "tap"
material = "water"
center = [0.1, 0.1, 0.2]
direction = [-1.0, 0.0, 0.0]
radius = 0.02
speed = 2.0
max_particles = 300

[physics.pressure]
speed_of_sound = 20.0

[physics.artificial_viscosity]

[physics.elasticity]
"""


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    return rc, err


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# --------------------------------------------------------------------------- the state
def test_removing_fluid_keeps_solid_slots_and_the_fluid_order():
    s = ParticleState(0, capacity=16)
    s.append(kind=np.full(2, Kind.BOUNDARY, np.int8), id=np.full(2, -1))
    s.n_boundary = 2
    kinds = [Kind.SOLID] * 3 + [Kind.FLUID] * 6
    s.append(kind=np.array(kinds, np.int8), id=np.arange(9, dtype=np.int32),
             x=np.arange(27.0).reshape(9, 3))
    before = {k: getattr(s, k).copy() for k in FIELDS}
    s.remove_fluid(np.array([8, 6]))  # ids 6 and 4
    assert s.n == 9
    np.testing.assert_array_equal(s.id[:5], before["id"][:5])  # walls and solids stay
    np.testing.assert_array_equal(s.x[:5], before["x"][:5])
    np.testing.assert_array_equal(s.id[5:], [3, 5, 7, 8])  # fluid order kept
    np.testing.assert_array_equal(s.x[5:], before["x"][[5, 7, 9, 10]])
    with pytest.raises(ValueError):
        s.remove_fluid(np.array([3]))  # a solid
    s.append(kind=np.array([Kind.SOLID], np.int8), id=np.array([9], np.int32))
    with pytest.raises(ValueError):  # a solid in the tail would have to move
        s.remove_fluid(np.array([5]))


def test_assembly_stores_solids_before_fluids_with_ids_in_scene_order(tmp_path):
    """In an open container (a box keeps the scene's order: it loses no particle)."""
    box = write(tmp_path, "box.toml", MIXED.replace('type = "floor"', 'type = "box"'))
    s = assemble(load_scene(box), box).state
    np.testing.assert_array_equal(s.id[s.moving], np.arange(s.n - s.n_boundary))
    assert s.kind[s.n_boundary] == Kind.FLUID
    path = write(tmp_path, "mixed.toml", MIXED)
    asm = assemble(load_scene(path), path)
    s = asm.state
    kind = s.kind[s.moving]
    first_fluid = int(np.argmax(kind == Kind.FLUID))
    assert np.all(kind[:first_fluid] == Kind.SOLID) and np.all(kind[first_fluid:] == Kind.FLUID)
    # ids follow the scene's bodies: the pool (listed first) has the smallest
    pool = s.id[s.moving][s.body[s.moving] == 0]
    block = s.id[s.moving][s.body[s.moving] == 1]
    assert pool.max() < block.min() and s.next_id == len(kind)
    assert [b.name for b in asm.bodies] == ["pool", "block"]


# --------------------------------------------------------------------------- runs
def test_a_drifting_blob_in_an_open_domain_leaves_entirely(tmp_path, capsys):
    path = write(tmp_path, "drift.toml", DRIFT)
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", path, "--out", out, "--threads", "1")
    assert rc == ExitCode.OK, err
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "completed"
    assert rec["outflow"] == 48 == sum(f["outflow"] for f in rec["frames"])
    assert rec["particles"]["moving"] == 0
    assert all(f["clamped"] == 0 for f in rec["frames"])  # nothing held at a face
    assert "outflow: 48 fluid particles left the 'none' container" in err
    assert "note: the wall clamp" not in err
    # rows sorted by id; particles that left are gone from later frames
    seen = None
    for k in range(len(rec["frames"])):
        _, data = read_vtu(out / "particles" / f"frame_{k:05d}.vtu")
        ids = np.asarray(data["id"])
        assert np.all(np.diff(ids) > 0)
        assert seen is None or set(ids) <= seen
        seen = set(ids)
        assert len(ids) + sum(f["outflow"] for f in rec["frames"][:k + 1]) == 48
    assert seen == set()
    # the frames, the last ones empty, still mesh
    rc, err = run_cli(capsys, "mesh", out)
    assert rc == ExitCode.OK, err


def test_outflow_conserves_particles_and_leaves_the_solid_whole(tmp_path):
    path = write(tmp_path, "mixed.toml", MIXED)
    scene = load_scene(path)
    asm = assemble(scene, path)
    sim = Simulation(scene, asm)
    n0 = asm.state.n - asm.state.n_boundary
    solid_ids = np.sort(asm.state.id[asm.state.kind == Kind.SOLID])
    solid_slots = np.flatnonzero(asm.state.kind == Kind.SOLID)
    seen = []

    def on_frame(k, sim):
        s = sim.state
        seen.append({"moving": s.n - s.n_boundary,
                     "emitted": sum(e.emitted for e in sim.asm.emitters),
                     "solid_ids": np.sort(s.id[s.kind == Kind.SOLID]),
                     "solid_slots": np.flatnonzero(s.kind == Kind.SOLID),
                     "solid_x": s.x[s.kind == Kind.SOLID, 0].max()})

    run = Run(sim, tmp_path / "out", dump_scene(scene), on_frame=on_frame)
    run.execute()
    assert run.status == "completed"
    outflow = np.cumsum([f["outflow"] for f in run.frames])
    assert outflow[-1] > 50  # the jet and the pool's edge left
    assert seen[-1]["emitted"] > 0
    for rec, total in zip(seen, outflow):
        assert rec["moving"] + total == n0 + rec["emitted"]  # exact: counts
        np.testing.assert_array_equal(rec["solid_ids"], solid_ids)
        np.testing.assert_array_equal(rec["solid_slots"], solid_slots)  # never moved
    # the jelly reached the x = 0.3 m side (between frames) and was clamped there, not
    # removed: it bounced back whole
    assert sum(f["clamped_open"] for f in run.frames) > 0
    assert seen[-1]["solid_x"] < 0.3
    assert np.isfinite(sim.state.x).all()
