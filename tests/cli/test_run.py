"""Whole runs: every shipped scene, the output folder, the passes a scene builds, fail-fast
on instability, the wall safety clamp and the adaptive time step.

Runs go through ``sphsolid.cli.main`` in-process (captured with capsys) or through
``Simulation`` directly, on one Numba thread (``--threads 1``, and a fixture for the
in-process runs): the result does not depend on the thread count
(tests/unit/test_determinism.py), and on a busy machine a parallel region of these tiny runs
can cost milliseconds of thread hand-off per pass. ``cli.main`` sets Numba's thread count
for the whole process, so the fixture puts the caller's count back after every test.
"""
from __future__ import annotations

import json
import math
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numba
import numpy as np
import pytest

from sphsolid.assemble import assemble
from sphsolid.cli import main
from sphsolid.errors import ExitCode
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation, frame_times
from sphsolid.step import Pass, build_passes

REPO = Path(__file__).resolve().parents[2]
SCENES = sorted((REPO / "scenes").glob("*.toml"))
FIELDS = ("velocity", "density", "pressure", "kind", "body", "id")
HEALTH = ("max_speed", "density_error_mean", "density_error_max", "nan_count", "clamped",
          "clamped_open", "outflow",
          "out_of_container")


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def write_scene(tmp_path, text, name="scene.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def read_frames(out: Path):
    files = sorted((out / "particles").glob("frame_*.vtu"))
    return files, [meshio.read(f) for f in files]


def assert_frame_ok(mesh):
    n = len(mesh.points)
    assert n > 0
    assert mesh.points.dtype == np.float32 and mesh.points.shape == (n, 3)
    assert np.isfinite(mesh.points).all()
    for key in FIELDS:
        assert key in mesh.point_data, key
        a = mesh.point_data[key]
        assert a.shape == ((n, 3) if key == "velocity" else (n,)), (key, a.shape)
        assert np.isfinite(a).all(), key
    np.testing.assert_array_equal(mesh.point_data["id"], np.arange(n))


def pvd_entries(out: Path):
    root = ET.parse(out / "particles.pvd").getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(ds.get("timestep")), ds.get("file")) for ds in root.iter("DataSet")]


# --------------------------------------------------------------------------- shipped scenes
MAX_MOVING = 3000  # particles per shipped scene in this smoke test


def coarse_overrides(path) -> list[str]:
    """Overrides that make a shipped scene a seconds-long smoke run: two frames 1 ms apart
    and, where its bodies would hold more than MAX_MOVING particles, a coarser spacing k d.

    The spacing is a multiple of the scene's own that still divides the container's edges
    (the sampler refuses a body flush with a container face otherwise: its last lattice
    site would lie beyond the last full cell), and that leaves every box or sphere body at
    least 3 particles across.
    """
    scene = load_scene(path)
    d = scene.simulation.particle_spacing
    lo = np.asarray(scene.container.lower)
    lengths = list(np.subtract(scene.container.upper, lo))
    volume, thinnest = 0.0, math.inf
    for b in scene.bodies:
        if b.shape == "box":
            ext = np.subtract(b.upper, b.lower)
            volume += float(np.prod(ext))
            thinnest = min(thinnest, float(ext.min()))
        elif b.shape == "sphere":
            volume += 4.0 / 3.0 * math.pi * b.radius ** 3
            thinnest = min(thinnest, 2.0 * b.radius)
    best = d
    for k in range(1, 50):
        dk = k * d
        if dk > thinnest / 3.0:
            break
        if any(abs(x / dk - round(x / dk)) > 1e-6 for x in lengths):
            continue
        best = dk
        if volume / dk ** 3 <= MAX_MOVING:
            break
    return ["simulation.end_time=0.002", "simulation.fps=1000",
            f"simulation.particle_spacing={best!r}"]


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_scene_runs(path, tmp_path, capsys):
    assert len(SCENES) >= 2
    overrides = coarse_overrides(path)
    out = tmp_path / "out"
    argv = ["run", path, "--out", out, "--quiet", "--threads", "1"]
    for ov in overrides:
        argv += ["--set", ov]
    rc, _, err = run_cli(capsys, *argv)
    assert rc == ExitCode.OK, err
    files, meshes = read_frames(out)
    assert [f.name for f in files] == [f"frame_{k:05d}.vtu" for k in range(3)]
    for m in meshes:
        assert_frame_ok(m)
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "completed"
    assert all(f["nan_count"] == 0 and f["out_of_container"] == 0 for f in rec["frames"])
    assert rec["steps"] >= 2
    assert [f["time"] for f in rec["frames"]] == [0.0, 0.001, 0.002]
    assert load_scene(out / "scene.toml") == load_scene(path, overrides)


# --------------------------------------------------------------------------- output folder
SMALL = """
[simulation]
end_time = 0.03
fps = 100
particle_spacing = 0.04
gravity = [0.0, 0.0, -9.81]

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.4, 0.16, 0.32]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-6

[[bodies]]
name = "column"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.12, 0.16, 0.24]

[[bodies]]
name = "drop"
material = "water"
shape = "sphere"
center = [0.3, 0.08, 0.2]
radius = 0.05
velocity = [0.0, 0.0, -1.0]

[physics.pressure]
eos = "linear"

[physics.viscosity]

[physics.artificial_viscosity]
alpha = 0.05
"""


def test_output_folder(tmp_path, capsys):
    scene_path = write_scene(tmp_path, SMALL)
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.OK, err
    fps = 100.0
    n_frames = len(frame_times(0.03, fps))
    assert n_frames == 4

    # frames: float32 points and the documented point data
    files, meshes = read_frames(out)
    assert len(files) == n_frames
    for m in meshes:
        assert_frame_ok(m)
    n = len(meshes[0].points)
    assert all(len(m.points) == n for m in meshes)
    body = meshes[0].point_data["body"]
    assert set(np.unique(body)) == {0, 1}
    np.testing.assert_array_equal(meshes[0].point_data["kind"], 0)  # all fluid
    # frame 0 is the initial state: the drop's velocity, the column at rest
    v0 = meshes[0].point_data["velocity"]
    np.testing.assert_array_equal(v0[body == 1], np.array([[0.0, 0.0, -1.0]], np.float32)
                                  .repeat((body == 1).sum(), 0))
    np.testing.assert_array_equal(v0[body == 0], 0.0)
    assert not np.array_equal(meshes[0].points, meshes[-1].points)  # it moved
    assert meshio.read(out / "walls.vtu").points.shape[1] == 3

    # particles.pvd: every frame with its time
    entries = pvd_entries(out)
    assert [f for _, f in entries] == [f"particles/frame_{k:05d}.vtu" for k in range(n_frames)]
    np.testing.assert_allclose([t for t, _ in entries], np.arange(n_frames) / fps, rtol=1e-9,
                               atol=1e-12)
    for _, f in entries:
        assert (out / f).is_file()

    # run.json
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "completed" and rec["failure"] is None
    for key in ("sphsolid", "python", "numpy", "numba"):
        assert rec["versions"][key]
    assert rec["versions"]["numba"] == numba.__version__
    assert rec["threads"] == 1
    assert rec["steps"] > n_frames
    ts = rec["time_step"]
    assert 0.0 < ts["min"] <= ts["mean"] <= ts["max"]
    assert sum(ts["limited_by"].values()) == rec["steps"]
    assert rec["passes"] == ["neighbors", "density", "eos", "body_force",
                             "pressure_and_artificial_viscosity", "viscosity", "time_step",
                             "integrate"]
    assert list(rec["seconds_per_pass"]) == rec["passes"]
    assert all(v >= 0.0 for v in rec["seconds_per_pass"].values())
    assert rec["particles"]["moving"] == n
    assert rec["simulated_time"] == pytest.approx(0.03, abs=1e-15)
    assert [f["frame"] for f in rec["frames"]] == list(range(n_frames))
    for k, f in enumerate(rec["frames"]):
        for key in HEALTH:
            assert key in f, key
        assert f["time"] == k / fps  # frames land exactly on k / fps
        assert f["nan_count"] == 0 and f["out_of_container"] == 0
        assert f["density_error_max"] >= f["density_error_mean"] >= 0.0
        assert f["clamped"] >= 0
    assert rec["frames"][0]["max_speed"] == pytest.approx(1.0, rel=1e-12)
    assert rec["frames"][-1]["max_speed"] > 0.0

    # OUT/scene.toml is the resolved scene: it re-loads and gives the same frames again
    scene = load_scene(out / "scene.toml")
    assert scene == load_scene(scene_path)
    out2 = tmp_path / "again"
    rc, _, err = run_cli(capsys, "run", out / "scene.toml", "--out", out2, "--quiet",
                         "--threads", "1")
    assert rc == ExitCode.OK, err
    files2, meshes2 = read_frames(out2)
    assert [f.name for f in files2] == [f.name for f in files]
    for a, b in zip(meshes, meshes2):
        assert np.array_equal(a.points, b.points)
        for key in FIELDS:
            assert np.array_equal(a.point_data[key], b.point_data[key]), key
    assert pvd_entries(out2) == entries


def test_overrides_are_in_the_written_scene(tmp_path, capsys):
    scene_path = write_scene(tmp_path, SMALL)
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                         "--set", "simulation.end_time=0.01")
    assert rc == ExitCode.OK, err
    written = load_scene(out / "scene.toml")
    assert written.simulation.end_time == 0.01
    assert written == load_scene(scene_path, ["simulation.end_time=0.01"])
    assert len(read_frames(out)[0]) == 2


# --------------------------------------------------------------------------- passes
def passes_of(tmp_path, text):
    p = write_scene(tmp_path, text, "passes.toml")
    scene = load_scene(p)
    asm = assemble(scene, p)
    return scene, asm, [q.name for q in build_passes(scene, asm)]


def test_only_named_effects_run(tmp_path, capsys):
    no_visc = SMALL.replace("[physics.viscosity]\n", "")
    scene, asm, names = passes_of(tmp_path, no_visc)
    assert scene.physics.viscosity is None
    assert "viscosity" not in names
    assert names == ["neighbors", "density", "eos", "body_force",
                     "pressure_and_artificial_viscosity", "time_step", "integrate"]
    out = tmp_path / "out"
    p = write_scene(tmp_path, no_visc, "novisc.toml")
    rc, _, err = run_cli(capsys, "run", p, "--out", out, "--quiet", "--threads", "1",
                         "--set", "simulation.end_time=0.01")
    assert rc == ExitCode.OK, err
    rec = json.loads((out / "run.json").read_text())
    assert rec["passes"] == names
    assert list(rec["seconds_per_pass"]) == names
    # the first call of each pass (compiling or loading Numba's cache) is reported apart
    assert list(rec["seconds_first_call_per_pass"]) == names
    assert all(v > 0.0 for v in rec["seconds_first_call_per_pass"].values())

    only_p = no_visc.replace("[physics.artificial_viscosity]\nalpha = 0.05\n", "")
    scene, asm, names = passes_of(tmp_path, only_p)
    assert scene.physics.artificial_viscosity is None
    assert names == ["neighbors", "density", "eos", "body_force", "pressure", "time_step",
                     "integrate"]
    sim = Simulation(scene, asm)
    assert sim.pass_names == names
    sim.step()  # every pass's first call: timed apart from the steps' cost
    assert all(sim.first_call_timers[k] > 0.0 and sim.timers[k] == 0.0 for k in names)
    first = dict(sim.first_call_timers)
    sim.advance_to(0.01)
    assert list(sim.timers) == names
    assert all(sim.timers[k] > 0.0 for k in names)
    assert sim.first_call_timers == first

    # a scene that calls for no pair effect (elasticity alone) has no neighbour search
    # and no density: tests/unit/test_effect_registry.py


# --------------------------------------------------------------------------- fail fast
# How the run is made to fail: a block falls freely in a tall box (the free-surface
# particles are under-dense, so the clamped pressure is zero and the whole block falls at g
# without deforming). The acoustic limit dt = cfl h / (c + v_max) shrinks as v_max = g t
# grows; with time_step.min = 1.2e-3 s, c = 10 m/s, h = 0.04 m and cfl = 0.4 (set in the
# scene, so that the prediction does not follow the default) it falls below
# the minimum when c + g t > cfl h / min, i.e. at t = (0.4 * 0.04 / 1.2e-3 - 10) / 9.81 =
# 0.34 s, after frames 0.0 ... 0.3 s were written (fps 10). A step below time_step.min is
# how the package detects a collapsing time step ("the run went unstable").
FALL = """
[simulation]
end_time = 1.0
fps = 10
particle_spacing = 0.04
gravity = [0.0, 0.0, -9.81]

[simulation.time_step]
min = 1.2e-3
cfl = 0.4

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.4, 0.4, 1.6]

[[materials]]
name = "water"
density = 1000.0

[[bodies]]
name = "block"
material = "water"
shape = "box"
lower = [0.12, 0.12, 1.36]
upper = [0.28, 0.28, 1.52]

[physics.pressure]
speed_of_sound = 10.0

[physics.artificial_viscosity]
alpha = 0.1
"""


def test_unstable_run_fails_fast(tmp_path, capsys):
    p = write_scene(tmp_path, FALL)
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, "run", p, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.UNSTABLE, err
    h, c, cfl, dt_min, g = 0.04, 10.0, 0.4, 1.2e-3, 9.81
    t_pred = (cfl * h / dt_min - c) / g

    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "unstable"
    f = rec["failure"]
    assert f["quantity"] == "time_step"
    assert "time_step.min" in f["message"]
    assert abs(f["time"] - t_pred) < 2 * dt_min, (f["time"], t_pred)
    assert f["step"] == rec["steps"] + 1
    n_moving = rec["particles"]["moving"]
    assert n_moving == 64
    ids = f["particle_ids"]
    assert 0 < len(ids) <= 10 and all(0 <= i < n_moving for i in ids)
    assert f["dump"] == "failure_dump.vtu"

    # stderr's last line: time, step, quantity and particle ids
    last = err.strip().splitlines()[-1]
    assert last.startswith("sphsolid: error: ")
    assert f"unstable at t = {f['time']:.6g} s" in last
    assert f"step {f['step']}" in last
    assert "[quantity: time_step;" in last
    assert f"particle ids {ids[:10]}" in last
    assert "Traceback" not in err

    # the dump holds the named particles, with every field and the force
    dump = meshio.read(out / "failure_dump.vtu")
    assert len(dump.points) == len(ids)
    np.testing.assert_array_equal(dump.point_data["id"], ids)
    assert dump.point_data["force"].shape == (len(ids), 3)
    # they were falling at ~ g t_fail when the step collapsed
    vz = dump.point_data["velocity"][:, 2]
    np.testing.assert_allclose(vz, -g * f["time"], rtol=0.02)

    # the frames written before are complete and readable
    files, meshes = read_frames(out)
    assert len(files) == 4 == len(rec["frames"])  # t = 0, 0.1, 0.2, 0.3
    for m in meshes:
        assert_frame_ok(m)
    entries = pvd_entries(out)
    assert [t for t, _ in entries] == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-12)
    assert rec["frames"][-1]["max_speed"] == pytest.approx(g * 0.3, rel=0.02)


# --------------------------------------------------------------------------- wall safety clamp
THROW = """
[simulation]
end_time = 1.0
fps = 30
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]

[[materials]]
name = "water"
density = 1000.0

[[bodies]]
name = "bullet"
material = "water"
shape = "box"
lower = [0.1, 0.1, 0.1]
upper = [0.12, 0.12, 0.12]
velocity = [-40.0, 25.0, -30.0]

[physics.pressure]
speed_of_sound = 5.0

[physics.artificial_viscosity]
alpha = 0.1
"""


def test_wall_safety_clamp_keeps_a_fast_particle_inside(tmp_path):
    p = write_scene(tmp_path, THROW)
    scene = load_scene(p)
    asm = assemble(scene, p)
    s = asm.state
    nb = s.n_boundary
    assert s.n - nb == 1
    sim = Simulation(scene, asm)
    sim.t_next_frame = scene.simulation.end_time
    sim.refresh_fields()
    lo, hi = asm.box_lo, asm.box_hi
    clamps = 0
    faces_hit = set()
    for _ in range(400):
        sim.step()
        x = s.x[nb]
        assert np.all(x >= lo) and np.all(x <= hi), (sim.steps, x)
        clamps += sim.clamped.sum()
        faces_hit |= {(a, int(x[a] >= hi[a])) for a in range(3) if x[a] in (lo[a], hi[a])}
    assert clamps > 0              # the safety net was needed ...
    assert len(faces_hit) >= 2     # ... on more than one wall
    assert np.isfinite(s.v[nb]).all()
    assert sim.frame_health()["out_of_container"] == 0


# --------------------------------------------------------------------------- time step
DT_SCENE = """
[simulation]
end_time = 1.0
fps = 200
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.3, 0.12, 0.2]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-6

[[bodies]]
name = "column"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.1, 0.12, 0.14]
velocity = [1.0, 0.0, 0.0]

[physics.pressure]

[physics.viscosity]

[physics.artificial_viscosity]
alpha = 0.1
"""


class CaptureIntegrate(Pass):
    """Stands in for the integrate pass: records what the time step saw, then integrates."""

    name = "integrate"

    def __init__(self, inner):
        self.inner = inner
        self.log = []

    def run(self, sim):
        s = sim.state
        nb = s.n_boundary
        self.log.append(dict(t=sim.t, t_frame=sim.t_next_frame, dt=sim.dt,
                             limit=sim.dt_limit, v=s.v[nb:].copy(), f=s.force[nb:].copy(),
                             m=s.mass[nb:].copy()))
        self.inner.run(sim)


def independent_limits(scene, asm, v, f, m):
    rule = scene.simulation.time_step
    h = asm.h
    v_max = math.sqrt(float(np.max(np.sum(v * v, axis=1))))
    a_max = math.sqrt(float(np.max(np.sum(f * f, axis=1) / (m * m))))
    lim = {"max": rule.max}
    ph = scene.physics
    if ph.pressure is not None:
        lim["acoustic_cfl"] = rule.cfl * h / (asm.c + v_max)
    if a_max > 0.0:
        lim["force"] = rule.force_factor * math.sqrt(h / a_max)
    nus = []
    if ph.viscosity is not None and asm.nu_max > 0.0:
        nus.append(asm.nu_max)
    if ph.artificial_viscosity is not None and ph.artificial_viscosity.alpha > 0.0:
        nus.append(ph.artificial_viscosity.alpha * h * asm.c / 10.0)
    if nus:
        lim["viscous"] = rule.viscous_factor * h * h / max(nus)
    return lim


def pressure_only(text):
    """The scene with its [physics.pressure] table alone (a fluid needs that one)."""
    return text[:text.index("[physics.viscosity]")]


@pytest.mark.parametrize("transform, overrides, binding", [
    (None, [], "acoustic_cfl"),
    (None, ["materials[0].kinematic_viscosity=0.5"], "viscous"),
    (None, ["simulation.time_step.max=1e-4"], "max"),
    # strong gravity and slow sound: the body-force limit 0.25 sqrt(h / a_max) is the
    # smallest in the first steps
    (pressure_only, ["simulation.gravity=[0.0, 0.0, -2000.0]",
                     "physics.pressure.speed_of_sound=5.0"], "force"),
], ids=["acoustic", "viscous", "max", "force"])
def test_time_step_respects_every_limit_and_lands_on_frames(tmp_path, transform, overrides,
                                                            binding):
    p = write_scene(tmp_path, transform(DT_SCENE) if transform else DT_SCENE)
    scene = load_scene(p, overrides)
    asm = assemble(scene, p)
    sim = Simulation(scene, asm)
    cap = CaptureIntegrate(sim.passes[-1])
    assert sim.passes[-1].name == "integrate"
    sim.passes = sim.passes[:-1] + (cap,)
    fps = scene.simulation.fps
    sim.refresh_fields()
    n_checked = 0
    for k in range(1, 5):
        first = len(cap.log)
        sim.advance_to(k / fps)
        assert sim.t == k / fps  # exactly, not approximately
        steps = cap.log[first:]
        assert steps, "no step in a frame"
        for i, st in enumerate(steps):
            lim = independent_limits(scene, asm, st["v"], st["f"], st["m"])
            dt = st["dt"]
            assert dt > 0.0
            for name, value in lim.items():
                assert dt <= value * (1.0 + 1e-12), (name, dt, value)
            left = st["t_frame"] - st["t"]
            assert dt <= left * (1.0 + 1e-12)
            # and it is the largest step the rule allows (not needlessly small)
            best = min(lim.values())
            if best >= left:
                assert dt == left and st["limit"] == "frame"
            elif best > 0.5 * left:
                assert dt == 0.5 * left
            else:
                assert dt == pytest.approx(best, rel=1e-12)
                assert st["limit"] == min(lim, key=lim.get)
            n_checked += 1
        assert steps[-1]["limit"] == "frame"
    assert n_checked == sim.steps
    assert binding in sim.dt_stats["limits"], sim.dt_stats["limits"]


# --------------------------------------------------------------------------- open faces
SIDE_JET = """
[simulation]
end_time = 0.12
fps = 25
particle_spacing = 0.01

[container]
type = "{container}"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]

[[materials]]
name = "water"
density = 1000.0

[[bodies]]
name = "pool"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.02]

[[emitters]]
name = "tap"
material = "water"
center = [0.12, 0.1, 0.12]
direction = [1.0, 0.0, 0.0]
radius = 0.02
speed = 2.0
max_particles = 2000

[physics.pressure]
speed_of_sound = 30.0

[physics.artificial_viscosity]
"""


@pytest.mark.parametrize("container", ["floor", "box"])
def test_a_run_whose_water_piles_against_open_faces_says_so_at_its_end(tmp_path, capsys,
                                                                         container):
    """A 2 m/s jet aimed at the x = 0.2 m face, 8 cm from it: in a floor container that
    face is no wall, so the water leaves through it, is removed and counted as outflow,
    and the run's end says how much left (validate's ballistic note says it before the
    run); nothing is held against the face, so no clamp note. In a closed box the wall
    particles stop the jet: no outflow, and the run ends without a line about it."""
    path = tmp_path / "jet.toml"
    path.write_text(SIDE_JET.format(container=container), encoding="utf-8")
    rc, out, err = run_cli(capsys, "run", path, "--out", tmp_path / "out", "--threads", "1")
    assert rc == ExitCode.OK, err
    notes = [ln for ln in err.splitlines() if ln.startswith("note: the wall clamp")]
    left = [ln for ln in err.splitlines() if ln.startswith("outflow:")]
    rec = json.loads((tmp_path / "out" / "run.json").read_text())
    assert notes == [], err
    assert all(f["clamped_open"] == 0 for f in rec["frames"])  # no solid, nothing held
    if container == "floor":
        assert rec["outflow"] == sum(f["outflow"] for f in rec["frames"]) > 100
        assert len(left) == 1 and f"{rec['outflow']} fluid particles left" in left[0], err
        assert "not walls" in left[0]
    else:
        assert rec["outflow"] == 0 and left == [], err
