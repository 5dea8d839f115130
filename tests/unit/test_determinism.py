"""Bit-for-bit determinism: the same scene gives identical particles for any Numba thread
count, and twice at the same thread count.

Every compiled pass writes only its own particle's entries (no parallel reductions, no
atomics) and the cell list lists each particle's neighbours in a fixed stencil order, so
the floating-point operations, and their order, do not depend on how ``prange`` splits
the work.

The runs are in-process with ``numba.set_num_threads`` (restored afterwards); only where
this process's Numba pool has fewer than 2 threads do they run in a child interpreter
started with ``NUMBA_NUM_THREADS=2``.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation

# A small dam break with every effect: pressure, Eq. (7) viscosity, artificial viscosity.
# 8 x 10 x 15 = 1,200 water particles (plus 5,424 wall particles); the column starts moving
# into the x = 0 wall and sideways, so pressure, both viscosities and the walls all act
# within the 50 steps.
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

STEPS = 50

# A 1 m/s jet (an emitter: the particle count grows every 0.02 s) falls on an elastic
# block on a floor: emission, elastic stress and force, and fluid-solid contact. 200
# steps reach t ~ 0.05 s, after the jet from 4 cm above has hit the block (t ~ 0.035 s).
JET = """
[simulation]
end_time = 1.0
fps = 50
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "floor"
lower = [-0.12, -0.12, 0.0]
upper = [0.12, 0.12, 0.32]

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
upper = [0.06, 0.06, 0.08]

[[emitters]]
name = "tap"
material = "water"
center = [0.0, 0.0, 0.12]
radius = 0.03
speed = 1.0
max_particles = 600

[physics.pressure]
eos = "linear"

[physics.viscosity]

[physics.artificial_viscosity]
alpha = 0.05

[physics.elasticity]
"""
JET_STEPS = 200
DFSPH_STEPS = 40  # DFSPH's steps are several times the cost; 40 reach the block


# A water block thrown at 1 m/s through the open x = 0.2 m face of a floor container:
# particles leave (outflow) from the first steps on, so storage is compacted and the
# neighbour lists rebuilt in the middle of the steps. 5 x 6 x 5 = 150 particles.
OUTFLOW = """
[simulation]
end_time = 1.0
fps = 50
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "floor"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-3

[[bodies]]
name = "block"
material = "water"
shape = "box"
lower = [0.1, 0.04, 0.0]
upper = [0.2, 0.16, 0.1]
velocity = [1.0, 0.2, 0.0]

[physics.pressure]
speed_of_sound = 15.0

[physics.viscosity]

[physics.artificial_viscosity]
"""
OUTFLOW_STEPS = 150


# The shipped droplet (the paper's surface tension, with its averaged normals, area
# normalisation and Shepard-smoothed curvature) at R/d = 5: 515 particles, no walls.
DROP_STEPS = 120


@pytest.fixture(scope="module")
def drop_path(tmp_path_factory):
    text = (Path(__file__).resolve().parents[2] / "scenes" / "droplet.toml").read_text()
    assert "particle_spacing = 0.001 " in text
    p = tmp_path_factory.mktemp("det") / "drop.toml"
    p.write_text(text.replace("particle_spacing = 0.001 ", "particle_spacing = 0.002 "),
                 encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("det") / "dam.toml"
    p.write_text(textwrap.dedent(SCENE), encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def jet_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("det") / "jet.toml"
    p.write_text(JET, encoding="utf-8")
    return p


def run(path, threads: int, steps: int = STEPS):
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        scene = load_scene(path)
        asm = assemble(scene, path)
        x_start = asm.state.x.copy()
        sim = Simulation(scene, asm)
        # the fused WCSPH pass, or DFSPH's two solves where the scene asks for them
        pressure = ({"divergence_solve", "density_solve"}
                    if scene.physics.pressure.model == "dfsph"
                    else {"pressure_and_artificial_viscosity"})
        assert set(sim.pass_names) >= pressure | {"viscosity"}
        sim.t_next_frame = scene.simulation.end_time  # no frame inside the steps
        sim.refresh_fields()
        for _ in range(steps):
            sim.step()
        s = sim.state
        m = min(len(x_start), s.n)  # fewer after outflow
        assert numba.get_num_threads() == threads
        return {"x": s.x.copy(), "v": s.v.copy(), "density": s.density.copy(),
                "pressure": s.pressure.copy(), "force": s.force.copy(), "t": sim.t,
                "steps": sim.steps, "moved": np.abs(s.x[:m] - x_start[:m]).max(),
                "nb": s.n_boundary, "n": s.n,
                "emitted": sum(e.emitted for e in asm.emitters),
                "outflow": sim.outflow_count}
    finally:
        numba.set_num_threads(previous)


def thread_counts():
    """1 and 2 threads (and all of this machine's, if more)."""
    return sorted({1, 2, numba.config.NUMBA_NUM_THREADS})


def run_elsewhere(path, counts, tmp, steps=STEPS):
    """The runs in a fresh interpreter whose Numba pool has max(counts) threads: only used
    where this process's pool is smaller (NUMBA_NUM_THREADS is fixed at import)."""
    Path(tmp).mkdir(parents=True, exist_ok=True)
    out = Path(tmp) / "runs.npz"
    code = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import test_determinism as t
        res = {{n: t.run({str(path)!r}, n, {steps}) for n in {list(counts)!r}}}
        np.savez({str(out)!r}, **{{f"{{k}}_{{n}}": np.asarray(r[k]) for n, r in res.items()
                                   for k in r}})
    """)
    env = dict(os.environ, NUMBA_NUM_THREADS=str(max(counts)))
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=600)
    data = np.load(out)
    keys = ("x", "v", "density", "pressure", "force", "t", "steps", "moved", "nb", "n",
            "emitted", "outflow")
    return {n: {k: (data[f"{k}_{n}"] if data[f"{k}_{n}"].ndim else data[f"{k}_{n}"].item())
                for k in keys} for n in counts}


def runs(path, counts, tmp, steps=STEPS):
    if max(counts) <= numba.config.NUMBA_NUM_THREADS:
        return {n: run(path, n, steps) for n in counts}
    return run_elsewhere(path, counts, tmp, steps)


def assert_identical(a, b):
    for key in ("x", "v", "density", "pressure", "force"):
        assert np.array_equal(a[key], b[key]), key
    assert a["t"] == b["t"] and a["steps"] == b["steps"] and a["n"] == b["n"]


def test_thread_count_does_not_change_the_result(scene_path, tmp_path):
    before = numba.get_num_threads()
    counts = thread_counts()
    results = runs(scene_path, counts, tmp_path)
    assert numba.get_num_threads() == before  # restored
    ref = results[1]
    # the run did something: particles moved, pressure built up
    assert ref["steps"] == STEPS
    assert np.isfinite(ref["x"]).all() and np.isfinite(ref["v"]).all()
    assert ref["moved"] > 0.005, ref["moved"]
    assert np.abs(ref["pressure"][ref["nb"]:]).max() > 0.0
    for n, res in results.items():
        assert_identical(ref, res)


def test_same_thread_count_twice_is_identical(scene_path, tmp_path):
    a = runs(scene_path, [2], tmp_path / "a")[2]
    b = runs(scene_path, [2], tmp_path / "b")[2]
    assert_identical(a, b)


def test_emitter_and_elastic_body_thread_count_and_repeat(jet_path, tmp_path):
    """The jet on the elastic block: 1 and 2 threads (and all cores), and 2 threads twice,
    give identical particles (the emitted ones included)."""
    counts = thread_counts()
    results = runs(jet_path, counts, tmp_path / "a", JET_STEPS)
    again = runs(jet_path, [2], tmp_path / "b", JET_STEPS)[2]
    ref = results[1]
    assert ref["steps"] == JET_STEPS and ref["emitted"] > 0
    assert ref["n"] == ref["nb"] + 144 + ref["emitted"]
    assert np.isfinite(ref["x"]).all()
    # the jet reached the block (its top is at z = 0.08 m)
    jet = ref["x"][ref["nb"] + 144:]
    assert jet[:, 2].min() < 0.09, jet[:, 2].min()
    for n, res in results.items():
        assert_identical(ref, res)
    assert_identical(ref, again)


def test_dfsph_thread_count_and_repeat(tmp_path):
    """The jet on the elastic block with the implicit pressure (``model = "dfsph"``: its
    convergence tests sum the errors of all particles): 1 and 2 threads (and all cores),
    and 2 threads twice, give identical particles."""
    path = tmp_path / "jet_dfsph.toml"
    path.write_text(JET.replace('eos = "linear"', 'model = "dfsph"'), encoding="utf-8")
    counts = thread_counts()
    results = runs(path, counts, tmp_path / "a", DFSPH_STEPS)
    again = runs(path, [2], tmp_path / "b", DFSPH_STEPS)[2]
    ref = results[1]
    assert ref["emitted"] > 0 and np.abs(ref["pressure"][ref["nb"]:]).max() > 0.0
    for n, res in results.items():
        assert_identical(ref, res)
    assert_identical(ref, again)


def test_outflow_thread_count_and_repeat(tmp_path):
    """Particles leaving through an open face are removed in the middle of the steps: 1
    and 2 threads (and all cores), and 2 threads twice, give identical particles."""
    path = tmp_path / "outflow.toml"
    path.write_text(OUTFLOW, encoding="utf-8")
    counts = thread_counts()
    results = runs(path, counts, tmp_path / "a", OUTFLOW_STEPS)
    again = runs(path, [2], tmp_path / "b", OUTFLOW_STEPS)[2]
    ref = results[1]
    assert ref["outflow"] > 20 and ref["n"] == ref["nb"] + 150 - ref["outflow"]
    for n, res in results.items():
        assert_identical(ref, res)
        assert res["outflow"] == ref["outflow"]
    assert_identical(ref, again)


def test_surface_tension_thread_count_and_repeat(drop_path, tmp_path):
    """The droplet's surface-tension passes (several neighbour loops, per-particle
    normals, weights and area sums): 1 and 2 threads (and all cores), and 2 threads
    twice, give identical particles."""
    counts = thread_counts()
    results = runs(drop_path, counts, tmp_path / "a", DROP_STEPS)
    again = runs(drop_path, [2], tmp_path / "b", DROP_STEPS)[2]
    ref = results[1]
    assert ref["steps"] == DROP_STEPS and ref["moved"] > 1e-6, ref["moved"]
    for n, res in results.items():
        assert_identical(ref, res)
    assert_identical(ref, again)
