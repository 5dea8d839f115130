"""Fail fast, lose nothing: a run that goes wrong stops in the step where it does.

``tests/cli/test_run.py::test_unstable_run_fails_fast`` covers a collapsing time step (the
``time_step`` quantity). These cover the other two ways a step can fail: a non-finite
velocity or acceleration (the time-step pass sees it before anything moves) and a particle
tunnelling through a wall (the integrator sees it). A pass put in front of the step
poisons one particle at a chosen step; the run must stop in that very step with exit
code 4, name the time, the step, the quantity and the particle id on one stderr line,
write that particle to ``OUT/failure_dump.vtu``, and leave every frame written before it
readable, listed in the PVD and in run.json.
"""
from __future__ import annotations

import json

import meshio
import numba
import numpy as np
import pytest

from sphsolid import simulation
from sphsolid.cli import main
from sphsolid.errors import ExitCode
from sphsolid.step import Pass

SCENE = """
[simulation]
end_time = 0.1
fps = 100
particle_spacing = 0.02

[container]
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]

[[materials]]
name = "water"
density = 1000.0

[[bodies]]
name = "column"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.08, 0.08, 0.12]

[physics.pressure]

[physics.artificial_viscosity]
alpha = 0.1
"""
VICTIM = 17        # moving-particle id that is poisoned
POISON_STEP = 120  # the step (1-based) in which it happens


class Poison(Pass):
    """In step ``POISON_STEP``: ``how(sim, i)`` breaks particle ``VICTIM``."""

    name = "poison"

    def __init__(self, how):
        self.how = how
        self.at_t = None

    def run(self, sim):
        if sim.steps + 1 == POISON_STEP:
            self.at_t = sim.t
            # the particle with id VICTIM: storage slots are renumbered in cell order
            s = sim.state
            self.how(sim, s.n_boundary + int(s.id_order()[VICTIM]))


def nan_velocity(sim, i):
    sim.state.v[i, 0] = np.nan


def through_the_wall(sim, i):
    # far beyond the x = 0 wall sheet, moving on outwards
    sim.state.x[i, 0] = -0.5
    sim.state.v[i, 0] = -1.0


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


@pytest.mark.parametrize("how, quantity", [(nan_velocity, "acceleration"),
                                           (through_the_wall, "position")],
                         ids=["nan", "tunnel"])
def test_bad_particle_stops_the_run_in_its_step(tmp_path, capsys, monkeypatch, how, quantity):
    p = tmp_path / "scene.toml"
    p.write_text(SCENE, encoding="utf-8")
    out = tmp_path / "out"
    poison = Poison(how)
    build = simulation.build_passes
    monkeypatch.setattr(simulation, "build_passes",
                        lambda scene, asm: (poison,) + tuple(build(scene, asm)))
    rc = main(["run", str(p), "--out", str(out), "--quiet", "--threads", "1"])
    err = capsys.readouterr().err
    assert rc == ExitCode.UNSTABLE, err
    assert poison.at_t is not None

    rec = json.loads((out / "run.json").read_text())
    f = rec["failure"]
    assert rec["status"] == "unstable"
    assert f["quantity"] == quantity
    assert f["step"] == POISON_STEP and rec["steps"] == POISON_STEP - 1  # within the step
    assert f["time"] == poison.at_t
    assert VICTIM in f["particle_ids"]
    line = err.strip().splitlines()[-1]
    assert line.startswith("sphsolid: error: ") and "Traceback" not in err
    assert f"step {POISON_STEP}" in line and f"quantity: {quantity}" in line
    assert f"unstable at t = {f['time']:.6g} s" in line and str(VICTIM) in line

    dump = meshio.read(out / "failure_dump.vtu")
    assert VICTIM in dump.point_data["id"]
    assert np.isfinite(dump.points).all()  # NaNs are zeroed for ParaView

    # the frames before are complete: in the PVD, in run.json and readable
    kept = len(rec["frames"])
    assert kept == int(poison.at_t * 100 + 1e-9) + 1 >= 2
    files = sorted((out / "particles").glob("frame_*.vtu"))
    assert len(files) == kept
    assert (out / "particles.pvd").read_text().count("<DataSet") == kept
    for fpath in files:
        m = meshio.read(fpath)
        assert len(m.points) == 96 and np.isfinite(m.points).all()
        assert np.isfinite(m.point_data["velocity"]).all()
