"""Bit-for-bit determinism: the same scene gives identical particles for any Numba thread
count, and twice at the same thread count.

Every compiled pass writes only its own particle's entries (no parallel reductions, no
atomics) and the cell list orders neighbours by index, so the floating-point operations,
and their order, do not depend on how ``prange`` splits the work.
"""
from __future__ import annotations

import textwrap

import numba
import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation

# A small dam break with every effect: pressure, Eq. (7) viscosity, artificial viscosity.
# 8 x 10 x 15 = 1,200 water particles (plus the wall shell); the column starts with a
# sideways velocity so that the flow hits a wall within the 60 steps.
SCENE = """
[simulation]
end_time = 1.0
fps = 30
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.6, 0.2, 0.4]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-3

[[bodies]]
name = "column"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.16, 0.2, 0.3]
velocity = [-0.8, 0.3, 0.0]

[physics.pressure]
eos = "tait"
negative_pressure = "allow"

[physics.viscosity]

[physics.artificial_viscosity]
alpha = 0.1
"""

STEPS = 60


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("det") / "dam.toml"
    p.write_text(textwrap.dedent(SCENE), encoding="utf-8")
    return p


def run(path, threads: int):
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        scene = load_scene(path)
        asm = assemble(scene, path)
        x_start = asm.state.x.copy()
        sim = Simulation(scene, asm)
        assert set(sim.pass_names) >= {"pressure", "viscosity", "artificial_viscosity"}
        sim.t_next_frame = scene.simulation.end_time  # no frame inside the 60 steps
        sim.refresh_fields()
        for _ in range(STEPS):
            sim.step()
        s = sim.state
        assert numba.get_num_threads() == threads
        return {"x": s.x.copy(), "v": s.v.copy(), "density": s.density.copy(),
                "pressure": s.pressure.copy(), "force": s.force.copy(), "t": sim.t,
                "steps": sim.steps, "moved": np.abs(s.x - x_start).max(),
                "nb": s.n_boundary}
    finally:
        numba.set_num_threads(previous)


def thread_counts():
    """1 and 2 threads (and all of this machine's, if more)."""
    most = numba.config.NUMBA_NUM_THREADS
    return sorted({1, min(2, most), most})


def assert_identical(a, b):
    for key in ("x", "v", "density", "pressure", "force"):
        assert np.array_equal(a[key], b[key]), key
    assert a["t"] == b["t"] and a["steps"] == b["steps"]


def test_thread_count_does_not_change_the_result(scene_path):
    before = numba.get_num_threads()
    counts = thread_counts()
    assert 2 in counts, ("this machine offers only one Numba thread; the comparison "
                         "needs NUMBA_NUM_THREADS >= 2")
    results = {n: run(scene_path, n) for n in counts}
    assert numba.get_num_threads() == before  # restored
    ref = results[1]
    # the run did something: particles moved, pressure built up
    assert ref["steps"] == STEPS
    assert np.isfinite(ref["x"]).all() and np.isfinite(ref["v"]).all()
    assert ref["moved"] > 0.005, ref["moved"]
    assert np.abs(ref["pressure"][ref["nb"]:]).max() > 0.0
    for n, res in results.items():
        assert_identical(ref, res)


def test_same_thread_count_twice_is_identical(scene_path):
    n = min(2, numba.config.NUMBA_NUM_THREADS)
    assert_identical(run(scene_path, n), run(scene_path, n))
