"""Surfaces (sphsolid/surface): colour-field iso-surfaces, the skinned source mesh, the
mesh files and ``sphsolid mesh``.

The run folders here are made without stepping: the scene is assembled and frame 0
written as ``sphsolid run`` writes it; a second frame moves the solid rigidly.
"""
from __future__ import annotations

import atexit
import json
import functools
import math
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest
import trimesh

from sphsolid.cli import main
from sphsolid.errors import ExitCode
from sphsolid.kernels import CUBIC, w
from sphsolid.surface.field import colour_field, iso_surface
from sphsolid.surface.skin import Skin

REPO = Path(__file__).resolve().parents[2]
DUCK = REPO / "scenes" / "meshes" / "duck.obj"

SCENE = """
[simulation]
end_time = 0.1
fps = 30
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "{container}"
lower = [-0.16, -0.12, 0.0]
upper = [0.16, 0.12, 0.24]

[[materials]]
name = "water"
density = 1000.0

[[materials]]
name = "rubber"
kind = "solid"
density = 500.0
youngs_modulus = 1.0e5

[[bodies]]
name = "pool"
material = "water"
shape = "box"
lower = [-0.16, -0.12, 0.0]
upper = [0.16, 0.12, 0.08]

[[bodies]]
name = "duck"
material = "rubber"
shape = "mesh"
file = "{duck}"
translate = [-0.02, 0.0, 0.08]   # m: sitting on the water, touching it

[physics.pressure]
eos = "linear"

[physics.elasticity]
"""


_BUILT: dict = {}


def make_run(tmp_path, container="box", shift=(0.01, -0.005, 0.02), angle=0.3) -> Path:
    """A run folder ``tmp_path/out`` with frame 0 (as ``sphsolid run`` writes it) and
    frame 1 (the duck moved rigidly, the densities kept). Built once per argument set
    and copied."""
    key = (container, tuple(shift), angle)
    if key not in _BUILT:
        root = Path(tempfile.mkdtemp(prefix="sphsolid_mesh_test_"))
        atexit.register(shutil.rmtree, root, True)
        _BUILT[key] = _build_run(root, container, shift, angle)
    out = Path(tmp_path) / "out"
    shutil.copytree(_BUILT[key], out)
    return out


def _build_run(tmp_path, container, shift, angle) -> Path:
    from sphsolid.assemble import assemble
    from sphsolid.io.frames import FrameWriter
    from sphsolid.scene import dump_scene, load_scene
    from sphsolid.simulation import Simulation
    from sphsolid.state import Kind

    src = tmp_path / "scene.toml"
    src.write_text(textwrap.dedent(SCENE.format(container=container, duck=DUCK.as_posix())),
                   encoding="utf-8")
    scene = load_scene(src)
    asm = assemble(scene, src)
    out = tmp_path / "out"
    out.mkdir()
    (out / "scene.toml").write_text(dump_scene(scene), encoding="utf-8")
    writer = FrameWriter(out)
    Simulation(scene, asm).refresh_fields()  # densities, as frame 0 of a run has them
    st = asm.state
    writer.write(0, 0.0, st)
    solid = np.nonzero(st.kind == Kind.SOLID)[0]
    x = st.x[solid]
    c = x.mean(axis=0)
    st.x[solid] = (x - c) @ rotation_z(angle).T + c + np.asarray(shift)
    writer.write(1, 1 / 30, st)
    return out


def rotation_z(a):
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                     [0.0, 0.0, 1.0]])


def lattice_sphere(radius_d=8, d=0.01):
    n = radius_d + 2
    g = (np.arange(-n, n) + 0.5) * d
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return x[np.sum(x * x, axis=1) <= (radius_d * d) ** 2]


def sph_volumes(x, H):
    """V_j = 1 / sum_k W_jk over the set itself (the number-density model's m / rho)."""
    r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    q = r / H
    k = 8.0 / (math.pi * H ** 3)
    W = np.where(q <= 0.5, k * (6 * q ** 3 - 6 * q ** 2 + 1),
                 np.where(q < 1.0, 2 * k * (1 - q) ** 3, 0.0))
    return 1.0 / W.sum(axis=1)


@pytest.fixture(autouse=True)
def keep_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


# ------------------------------------------------------------------------ iso-surface
def test_sphere_is_closed_outward_and_the_right_size():
    d, R = 0.01, 0.08
    x = lattice_sphere(8, d)
    H = 2 * d
    m = iso_surface(x, sph_volumes(x, H), H, 0.35 * d)
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0  # outward winding
    assert abs(tm.volume / (4 / 3 * math.pi * R ** 3) - 1) < 0.10
    assert abs(tm.area / (4 * math.pi * R ** 2) - 1) < 0.15
    radial = m.vertices / np.linalg.norm(m.vertices, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)
    assert np.mean(np.sum(m.normals * radial, axis=1)) > 0.9  # normals point out
    # face normals agree with the vertex normals: winding and normals both outward
    fn = np.cross(m.vertices[m.faces[:, 1]] - m.vertices[m.faces[:, 0]],
                  m.vertices[m.faces[:, 2]] - m.vertices[m.faces[:, 0]])
    assert np.mean(np.sum(fn * m.normals[m.faces[:, 0]], axis=1) > 0) > 0.99



def test_touching_phases_meet_and_free_surfaces_stay():
    """Two lattice blocks stacked (A below z = 0, B above), V = d^3: with the other block as
    ``others`` (``field.touching_field``), A's top and B's bottom both lie on the plane
    z = 0 between their outermost layers (within 0.05 d; alone, each stops 0.1-0.2 d short
    of it and they leave a gap, 0.26 d between the layers of two_fluids). A's free faces
    do not move: its bottom face is the same with B there or not."""
    d = 0.01
    H = 2.0 * d
    g = (np.arange(-5, 5) + 0.5) * d
    z = (np.arange(0, 6) + 0.5) * d
    a = np.stack(np.meshgrid(g, g, -z, indexing="ij"), -1).reshape(-1, 3)
    b = np.stack(np.meshgrid(g, g, z, indexing="ij"), -1).reshape(-1, 3)
    va, vb = np.full(len(a), d ** 3), np.full(len(b), d ** 3)

    def faces(m):
        centre = np.all(np.abs(m.vertices[:, :2]) < 2 * d, axis=1)
        zs = m.vertices[centre, 2]
        return zs.min(), zs.max()

    alone_a, alone_b = iso_surface(a, va, H, 0.25 * d), iso_surface(b, vb, H, 0.25 * d)
    with_a = iso_surface(a, va, H, 0.25 * d, others=(b, vb))
    with_b = iso_surface(b, vb, H, 0.25 * d, others=(a, va))
    gap_alone = faces(alone_b)[0] - faces(alone_a)[1]
    assert gap_alone > 0.15 * d
    assert abs(faces(with_a)[1]) < 0.05 * d and abs(faces(with_b)[0]) < 0.05 * d
    assert faces(with_a)[0] == pytest.approx(faces(alone_a)[0], abs=1e-12)


def test_field_matches_the_kernel_sum_and_is_zero_on_the_grid_boundary():
    rng = np.random.default_rng(3)
    H = 0.02
    x = rng.uniform(0.0, 0.05, size=(40, 3))
    V = rng.uniform(0.5e-6, 1.5e-6, size=40)
    field, g = colour_field(x, V, H, 0.006)
    for face in (field[0], field[-1], field[:, 0], field[:, -1], field[:, :, 0], field[:, :, -1]):
        assert not face.any()
    assert np.allclose(g.lo / 0.006, np.round(g.lo / 0.006))  # nodes on multiples of h
    for idx in rng.integers(0, np.array(field.shape), size=(25, 3)):
        node = g.lo + g.spacing * idx
        ref = sum(V[j] * w(CUBIC, float(np.linalg.norm(node - x[j])), H) for j in range(40))
        assert field[tuple(idx)] == pytest.approx(ref, rel=1e-5, abs=1e-7)


def test_vertices_do_not_depend_on_the_thread_count():
    x = lattice_sphere(6, 0.01)
    x = x + 0.002 * np.sin(7.0 * x[:, [1, 2, 0]] / 0.01)  # disordered, not a lattice
    V = sph_volumes(x, 0.02)
    if numba.config.NUMBA_NUM_THREADS < 2:  # this process cannot run 2 threads: a child can
        code = textwrap.dedent(f"""
            import numpy as np, numba, sys
            sys.path.insert(0, {str(Path(__file__).parent)!r})
            from test_mesh import lattice_sphere, sph_volumes
            from sphsolid.surface.field import iso_surface
            x = lattice_sphere(6, 0.01); x = x + 0.002 * np.sin(7.0 * x[:, [1, 2, 0]] / 0.01)
            V = sph_volumes(x, 0.02); out = []
            for t in (1, 2):
                numba.set_num_threads(t); out.append(iso_surface(x, V, 0.02, 0.0035).vertices)
            sys.exit(0 if np.array_equal(out[0], out[1]) else 1)
            """)
        env = dict(os.environ, NUMBA_NUM_THREADS="2")
        assert subprocess.run([sys.executable, "-c", code], env=env).returncode == 0
        return
    numba.set_num_threads(1)
    one = iso_surface(x, V, 0.02, 0.0035)
    numba.set_num_threads(2)
    two = iso_surface(x, V, 0.02, 0.0035)
    assert np.array_equal(one.vertices, two.vertices)
    assert np.array_equal(one.faces, two.faces)


# ------------------------------------------------------------------------------- skin
@functools.lru_cache(maxsize=None)
def duck_and_particles(d=0.02):
    from sphsolid.geometry.mesh import load_closed_mesh, winding_numbers

    v, f = load_closed_mesh(DUCK)
    lo, hi = v.min(axis=0), v.max(axis=0)
    axes = [np.arange(a + d / 2, b, d) for a, b in zip(lo, hi)]
    p = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return v, f, p[winding_numbers(p, v, f) > 0.5]


def test_skin_is_the_source_at_rest_and_exact_under_rigid_motion():
    d = 0.02
    v, f, rest = duck_and_particles(d)
    skin = Skin(v, f, rest, d)
    assert np.abs(skin.vertices(rest) - v).max() < 1e-12
    Rm = rotation_z(0.7) @ np.array([[1, 0, 0], [0, math.cos(0.4), -math.sin(0.4)],
                                     [0, math.sin(0.4), math.cos(0.4)]])
    t = np.array([0.3, -0.1, 0.25])
    moved = skin.vertices(rest @ Rm.T + t)
    assert np.abs(moved - (v @ Rm.T + t)).max() < 1e-9
    m = skin.mesh(rest @ Rm.T + t)
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    assert tm.is_watertight and tm.volume > 0
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)


def test_skin_follows_a_bend():
    """A smooth non-affine deformation moves each vertex like the particles near it."""
    d = 0.02
    v, f, rest = duck_and_particles(d)
    skin = Skin(v, f, rest, d)

    def bend(p):
        return p + np.stack([np.zeros(len(p)), np.zeros(len(p)), 0.5 * p[:, 0] ** 2], axis=1)

    err = np.abs(skin.vertices(bend(rest)) - bend(v)).max()
    assert err < 0.05 * d


# ------------------------------------------------------------------ files and command
def run_mesh(capsys, *argv):
    rc = main(["mesh", *[str(a) for a in argv], "--jobs", "1", "--quiet"])
    out, err = capsys.readouterr()
    return rc, out, err


def test_mesh_command_writes_separate_closed_meshes(tmp_path, capsys):
    out = make_run(tmp_path)
    rc, _, err = run_mesh(capsys, out)
    assert rc == ExitCode.OK, err
    meshes = out / "meshes"
    for k in (0, 1):
        for name in ("water", "duck"):
            for ext in ("ply", "obj", "inc"):
                assert (meshes / f"{name}_{k:05d}.{ext}").is_file()
    water = trimesh.load(meshes / "water_00000.ply", process=False)
    duck = trimesh.load(meshes / "duck_00000.ply", process=False)
    for tm in (water, duck):
        assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    # the water (0 <= z <= 0.08) is not wrapped round the duck above it, and vice versa
    assert water.vertices[:, 2].max() < 0.08 + 0.5 * 0.02
    assert duck.vertices[:, 2].min() > 0.08 - 0.25 * 0.02
    # a box of water 0.32 x 0.24 x 0.08 m, only 4 particles deep: against the walls the
    # volumes are d^3 and iso 0.6 puts the surface ~0.15 d inside each wall (-10% here)
    assert 0.85 < water.volume / (0.32 * 0.24 * 0.08) < 1.05


def test_files_read_back_with_the_same_counts(tmp_path, capsys):
    out = make_run(tmp_path)
    assert run_mesh(capsys, out, "--frames", "0")[0] == ExitCode.OK
    import json

    rec = json.loads((out / "meshes" / "frame_00000.json").read_text())
    for m in rec["meshes"]:
        stem = out / "meshes" / f"{m['name']}_00000"
        for ext in ("ply", "obj"):
            tm = trimesh.load(f"{stem}.{ext}", process=False, maintain_order=True)
            assert (len(tm.vertices), len(tm.faces)) == (m["vertices"], m["faces"]), ext
        ply = trimesh.load(f"{stem}.ply", process=False)
        obj = trimesh.load(f"{stem}.obj", process=False, maintain_order=True)
        assert np.allclose(ply.vertices, obj.vertices, atol=1e-6)
        assert np.array_equal(ply.faces, obj.faces)
        inc = Path(f"{stem}.inc").read_text()
        a, b, c = (inc.index(s) for s in ("vertex_vectors", "normal_vectors", "face_indices"))
        assert a < b < c
        assert inc[a:].split("{", 1)[1].split(",", 1)[0].strip() == str(m["vertices"])
        assert inc[c:].split("{", 1)[1].split(",", 1)[0].strip() == str(m["faces"])


def test_skinned_duck_is_the_source_mesh_carried_rigidly(tmp_path, capsys):
    from sphsolid.geometry.mesh import load_closed_mesh

    shift, angle = np.array([0.01, -0.005, 0.02]), 0.3
    out = make_run(tmp_path, shift=shift, angle=angle)
    assert run_mesh(capsys, out)[0] == ExitCode.OK
    v, _ = load_closed_mesh(DUCK, 1.0, (-0.02, 0.0, 0.08))
    at_rest = trimesh.load(out / "meshes" / "duck_00000.ply", process=False)
    assert np.abs(at_rest.vertices - v).max() < 1e-6  # float32 in the file
    import meshio

    x0 = meshio.read(out / "particles" / "frame_00000.vtu")
    solid = x0.point_data["kind"] == 1
    c = x0.points[solid].astype(np.float64).mean(axis=0)
    expect = (v - c) @ rotation_z(angle).T + c + shift
    moved = trimesh.load(out / "meshes" / "duck_00001.ply", process=False)
    assert np.abs(moved.vertices - expect).max() < 2e-6  # float32 particle positions


def test_field_solids_and_resume(tmp_path, capsys):
    out = make_run(tmp_path)
    assert run_mesh(capsys, out, "--solids", "field")[0] == ExitCode.OK
    duck = trimesh.load(out / "meshes" / "duck_00000.ply", process=False)
    assert duck.is_watertight and duck.volume > 0
    ply = out / "meshes" / "water_00000.ply"
    before = ply.stat().st_mtime_ns
    rc, _, err = run_mesh(capsys, out, "--solids", "field")
    assert rc == ExitCode.OK and ply.stat().st_mtime_ns == before  # done frames are skipped
    rc = main(["mesh", str(out), "--solids", "field", "--jobs", "1"])
    assert "0 frames meshed, 2 already meshed" in capsys.readouterr().err
    assert run_mesh(capsys, out, "--solids", "field", "--force")[0] == ExitCode.OK
    assert ply.stat().st_mtime_ns != before
    before = ply.stat().st_mtime_ns
    assert run_mesh(capsys, out, "--iso", "0.5", "--frames", "1:")[0] == ExitCode.OK
    assert ply.stat().st_mtime_ns == before  # frame 0 untouched; frame 1 had other settings


def test_mesh_input_errors(tmp_path, capsys):
    rc, _, err = run_mesh(capsys, tmp_path / "nothing")
    assert rc == ExitCode.SCENE and "scene.toml" in err and len(err.strip().splitlines()) == 1
    out = make_run(tmp_path)
    rc, _, err = run_mesh(capsys, out, "--frames", "5:9")
    assert rc == ExitCode.SCENE and "no frame" in err



@pytest.mark.parametrize("jobs", ["1", "2"])
def test_an_unreadable_frame_is_an_input_error_naming_it(tmp_path, capsys, jobs):
    """A truncated, empty or fieldless particle file: one line naming it, exit 3, frames
    finished before it kept; not ``meshio.read``'s own exit 1 (``sys.exit``), nor a pool
    worker's end surfacing as a ``BrokenProcessPool`` traceback."""
    import meshio

    out = make_run(tmp_path)
    f1 = out / "particles" / "frame_00001.vtu"
    good = f1.read_bytes()
    m = meshio.read(f1)
    del m.point_data["density"]
    meshio.write(tmp_path / "fieldless.vtu", m)
    cases = {"truncated": good[:3000], "empty": b"",
             "fieldless": (tmp_path / "fieldless.vtu").read_bytes()}
    if jobs == "2":
        # a worker reads the file with the same code as the parent; what the pool adds is
        # how a worker's error comes back, which one case shows (each case starts a pool)
        cases = {"truncated": cases["truncated"]}
    for what, data in cases.items():
        f1.write_bytes(data)
        rc = main(["mesh", str(out), "--jobs", jobs, "--quiet", "--force"])
        cap = capsys.readouterr()
        assert rc == ExitCode.SCENE, (what, cap.err)
        lines = cap.err.strip().splitlines()
        assert len(lines) == 1 and "frame_00001.vtu" in lines[0], (what, cap.err)
        assert "Traceback" not in cap.err + cap.out
        if what == "fieldless":
            assert "density" in lines[0]
        if jobs == "1":  # frame 0 came first and is kept
            assert (out / "meshes" / "frame_00000.json").is_file()


def test_parallel_jobs_write_the_same_files(tmp_path, capsys):
    """Two worker processes (each on its own Numba threads) write byte-identical files to
    one process meshing both frames."""
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b")
    assert run_mesh(capsys, a)[0] == ExitCode.OK
    rc = main(["mesh", str(b), "--jobs", "2", "--quiet"])
    assert rc == ExitCode.OK, capsys.readouterr().err
    for k in (0, 1):
        for name in ("water", "duck"):
            fa = (a / "meshes" / f"{name}_{k:05d}.ply").read_bytes()
            fb = (b / "meshes" / f"{name}_{k:05d}.ply").read_bytes()
            assert fa == fb


@pytest.mark.slow
def test_a_dask_cluster_meshes_and_renders_the_same_files(tmp_path, capsys):
    """``mesh --scheduler`` and ``render --scheduler`` on a local Dask cluster of two
    worker processes (one thread each) write the files one local process writes, byte for
    byte, and the progress line says where the frames ran."""
    from dask import distributed

    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b")
    assert run_mesh(capsys, a)[0] == ExitCode.OK
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        rc = main(["mesh", str(b), "--scheduler", cluster.scheduler_address])
        cap = capsys.readouterr()
        assert rc == ExitCode.OK, cap.err
        assert f"on the Dask cluster at {cluster.scheduler_address}" in cap.err + cap.out
        for k in (0, 1):
            for name in ("water", "duck"):
                for ext in ("ply", "obj", "inc"):
                    fa = (a / "meshes" / f"{name}_{k:05d}.{ext}").read_bytes()
                    fb = (b / "meshes" / f"{name}_{k:05d}.{ext}").read_bytes()
                    assert fa == fb, (name, k, ext)
        if shutil.which("povray"):
            rc = main(["render", str(b), "--scheduler", cluster.scheduler_address,
                       "--width", "64", "--height", "48", "--quiet"])
            assert rc == ExitCode.OK, capsys.readouterr().err
            assert (b / "render" / "frame_00001.png").stat().st_size > 0


def test_an_unreachable_scheduler_is_a_tool_error(tmp_path, capsys):
    """No scheduler at the address: exit 7 and one line naming it, nothing meshed."""
    import dask

    out = make_run(tmp_path)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        rc = main(["mesh", str(out), "--scheduler", "tcp://127.0.0.1:9", "--quiet"])
    cap = capsys.readouterr()
    assert rc == ExitCode.TOOL, cap.err
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "tcp://127.0.0.1:9" in lines[0], cap.err
    assert "Traceback" not in cap.err
    assert not (out / "meshes" / "frame_00000.json").exists()


def test_ctrl_c_stops_parallel_meshing_at_once(tmp_path):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) on ``sphsolid
    mesh --jobs 2``: exit 130 with one line and no traceback, no worker left running, no
    temporary file, and every mesh written is complete. The parent must not wait on
    workers that have taken the same signal (that wait lasts seconds to minutes)."""
    import signal

    from _signals import stop_process
    from sphsolid.errors import ExitCode
    from sphsolid.io.frames import FrameWriter

    src = make_run(tmp_path)
    out = tmp_path / "many"
    out.mkdir()
    shutil.copy(src / "scene.toml", out / "scene.toml")
    writer = FrameWriter(out)
    import meshio

    m = meshio.read(src / "particles" / "frame_00000.vtu")
    from sphsolid.assemble import assemble
    from sphsolid.scene import load_scene

    scene = load_scene(out / "scene.toml")
    st = assemble(scene, out / "scene.toml").state
    st.density[st.n_boundary:] = m.point_data["density"][np.argsort(m.point_data["id"])]
    for k in range(48):
        writer.write(k, k / 30, st)
    # a fine grid, so that each frame takes a while (0.07 d: a stop that waits for the
    # frames in hand, or takes the next queued one, needs about 10 s)
    cmd = [sys.executable, "-m", "sphsolid", "mesh", str(out), "--jobs", "2", "--grid", "0.07"]
    def two_meshes():  # the number of frames meshed when the signal is sent, once >= 2
        n = len(list((out / "meshes").glob("water_*.ply")))
        return n if n >= 2 else 0

    res = stop_process(cmd, signal.SIGINT, two_meshes, group=True, poll=0.02)
    err, waited, at_signal = res.err, res.waited, res.at_signal
    assert res.returncode == ExitCode.INTERRUPTED, err
    assert "interrupted" in err and "Traceback" not in err and "Exception" not in err
    assert waited < 5.0, f"took {waited:.1f} s to stop"  # measured 0.2 s
    left = subprocess.run(["pgrep", "-f", str(out)], capture_output=True, text=True).stdout
    assert left.strip() == "", "a worker outlived the command"
    meshes = sorted((out / "meshes").iterdir())
    assert not [p for p in meshes if p.name.startswith(".")]  # no temporary files
    done = [p for p in meshes if p.name.startswith("water_") and p.suffix == ".ply"]
    assert 2 <= len(done) < 48
    # no frame started after the signal: at most the two in hand were finished (a pool
    # that counts the stop as a frame's failure gives the worker the next frame queued)
    assert len(done) <= at_signal + 2, (at_signal, len(done))
    for p in done:
        assert trimesh.load(p, process=False).is_watertight


def test_in_process_meshing_keeps_ctrl_c(tmp_path):
    """``--jobs 1`` meshes in the command's own process: it must not take on the workers'
    SIGINT policy (SIG_IGN there would make Ctrl-C do nothing, in this process and in
    every child it starts afterwards)."""
    import signal

    before = signal.getsignal(signal.SIGINT)
    out = make_run(tmp_path / "in_process")
    assert main(["mesh", str(out), "--jobs", "1", "--quiet"]) == ExitCode.OK
    assert signal.getsignal(signal.SIGINT) is before



def test_a_frame_written_again_is_meshed_again(tmp_path, capsys):
    """``sphsolid run --overwrite`` writes the frames again but leaves ``meshes/``: the
    record of each frame holds the particle file it was made from (name, size, mtime),
    and a changed file is meshed again while an unchanged one is skipped (a check on the
    mesh files alone would call both 'already meshed' and keep the old meshes)."""
    import meshio

    out = make_run(tmp_path)
    assert run_mesh(capsys, out)[0] == ExitCode.OK
    duck1 = (out / "meshes" / "duck_00001.ply").read_bytes()
    water0 = (out / "meshes" / "water_00000.ply").stat().st_mtime_ns
    # frame 1 written again with the duck 3 cm higher, as a new run would write it
    f1 = out / "particles" / "frame_00001.vtu"
    m = meshio.read(f1)
    from sphsolid.state import Kind

    solid = m.point_data["kind"] == int(Kind.SOLID)
    assert solid.any()
    m.points[solid, 2] += 0.03
    meshio.write(f1, m)
    rc = main(["mesh", str(out), "--jobs", "1"])
    err = capsys.readouterr().err
    assert rc == ExitCode.OK and "1 frame meshed, 1 already meshed" in err, err
    assert (out / "meshes" / "duck_00001.ply").read_bytes() != duck1
    assert (out / "meshes" / "water_00000.ply").stat().st_mtime_ns == water0
    rec = json.loads((out / "meshes" / "frame_00001.json").read_text())
    assert rec["source"]["bytes"] == f1.stat().st_size



def test_a_meshing_stopped_between_its_files_leaves_the_frame_unmeshed(tmp_path, capsys,
                                                                      monkeypatch):
    """``mesh_frame`` writes a frame's files one phase at a time and its record last; the
    old record goes first, so that a re-mesh stopped after the first phase cannot leave
    the old record beside a new water mesh for the next ``mesh`` to skip as already
    meshed."""
    from sphsolid.surface import meshing
    from sphsolid.surface.meshing import RunOutput, Settings, frame_is_meshed, mesh_frame

    out = make_run(tmp_path)
    assert run_mesh(capsys, out)[0] == ExitCode.OK
    run = RunOutput(out)
    assert frame_is_meshed(run, 1, Settings())
    real = meshing.write_pov_inc

    def stop_after_the_first_phase(path, *a, **kw):
        real(path, *a, **kw)
        raise KeyboardInterrupt

    monkeypatch.setattr(meshing, "write_pov_inc", stop_after_the_first_phase)
    with pytest.raises(KeyboardInterrupt):
        mesh_frame(out, 1, Settings(iso=0.5))
    monkeypatch.setattr(meshing, "write_pov_inc", real)
    assert not frame_is_meshed(RunOutput(out), 1, None)
    rc = main(["mesh", str(out), "--frames", "1", "--jobs", "1"])
    err = capsys.readouterr().err
    assert rc == ExitCode.OK and "1 frame meshed, 0 already meshed" in err, err



def test_mesh_names_never_collide(tmp_path):
    """Fluid meshes are named after their material and solid ones after their body; a clash
    gets a suffix checked against every name already taken, and names that would share a
    POV-Ray identifier ("a-b", "a_b") or a file on a case-blind file system ("Duck",
    "duck") are kept apart too: a fluid "water" and solid bodies "water" and "water_2"
    must not give two solids the files water_2_NNNNN.*."""
    from sphsolid.surface.meshing import RunOutput
    from sphsolid.surface.writers import pov_identifier

    def box(name, x0):
        return (f'[[bodies]]\nname = "{name}"\nmaterial = "rubber"\nshape = "box"\n'
                f"lower = [{x0}, 0.0, 0.0]\nupper = [{x0 + 0.04}, 0.04, 0.04]\n")

    out = tmp_path / "run"
    (out / "particles").mkdir(parents=True)
    (out / "particles" / "frame_00000.vtu").write_bytes(b"")  # not read here
    text = textwrap.dedent("""
        [simulation]
        particle_spacing = 0.01
        [container]
        lower = [0.0, 0.0, 0.0]
        upper = [0.5, 0.1, 0.1]
        [[materials]]
        name = "water"
        [[materials]]
        name = "rubber"
        kind = "solid"
        density = 1100.0
        youngs_modulus = 1.0e5
        [physics.pressure]
        [physics.elasticity]
    """)
    text += "".join(box(n, 0.05 * k) for k, n in enumerate(
        ["water", "water_2", "a-b", "a_b", "Duck", "duck"]))
    text += ('[[bodies]]\nname = "pool"\nmaterial = "water"\nshape = "box"\n'
             "lower = [0.35, 0.0, 0.0]\nupper = [0.45, 0.1, 0.05]\n")
    (out / "scene.toml").write_text(text, encoding="utf-8")
    names = [p.name for p in RunOutput(out).phases]
    assert len(names) == 7
    assert names[0] == "water" and "water_2" in names  # the fluid keeps its material's name
    keys = {pov_identifier(n).lower() for n in names}
    assert len(keys) == len(names), names



def test_a_mesh_file_edited_after_the_run_is_refused(tmp_path, capsys):
    """``run.json`` records each mesh body's file and SHA-256; ``mesh`` skins a solid only
    from that same file, and refuses an edited one (exit 3, naming it and the
    ``--solids field`` way round): a mesh scaled by 2 after the run would otherwise be
    skinned onto the run's particles at twice the size."""
    cube = tmp_path / "cube.obj"
    v = [(x, y, z) for x in (0.02, 0.06) for y in (0.02, 0.06) for z in (0.0, 0.04)]
    quads = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    faces = [(a, b, c) for q in quads for (a, b, c) in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    cube.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v)
                    + "".join(f"f {a} {b} {c}\n" for a, b, c in faces), encoding="utf-8")
    scene = tmp_path / "cube.toml"
    scene.write_text(textwrap.dedent(f"""
        [simulation]
        end_time = 0.02
        fps = 100
        particle_spacing = 0.01
        [container]
        lower = [0.0, 0.0, 0.0]
        upper = [0.1, 0.1, 0.1]
        [[materials]]
        name = "rubber"
        kind = "solid"
        density = 1100.0
        youngs_modulus = 1.0e5
        [[bodies]]
        name = "cube"
        material = "rubber"
        shape = "mesh"
        file = "{cube.as_posix()}"
        [physics.elasticity]
    """), encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(scene), "--out", str(out), "--quiet", "--threads", "1"]) == ExitCode.OK
    import hashlib

    rec = json.loads((out / "run.json").read_text())["mesh_files"]["cube"]
    assert rec["sha256"] == hashlib.sha256(cube.read_bytes()).hexdigest()
    assert run_mesh(capsys, out, "--frames", "0")[0] == ExitCode.OK
    cube.write_text(cube.read_text().replace("0.06", "0.09"), encoding="utf-8")
    rc, _, err = run_mesh(capsys, out, "--frames", "1")
    assert rc == ExitCode.SCENE and "cube.obj" in err and "--solids field" in err, err
    assert len(err.strip().splitlines()) == 1
    rc, _, err = run_mesh(capsys, out, "--frames", "1", "--solids", "field")
    assert rc == ExitCode.OK, err


def test_mesh_a_folder_of_runs(tmp_path, capsys):
    """``sphsolid run scenes/duck_stream.toml`` writes to the scene's ``out/duck_stream``;
    ``sphsolid mesh out/`` then meshes every run folder directly inside ``out/``, not
    exit 3 with 'out holds no run'. A folder with no run in it or below keeps that error."""
    parent = tmp_path / "out"
    a = make_run(parent / "a")
    b = make_run(parent / "b")
    # make_run puts each run in <dir>/out: move them up to out/a and out/b
    for src, dst in ((a, parent / "run_a"), (b, parent / "run_b")):
        shutil.move(str(src), str(dst))
    rc, _, err = run_mesh(capsys, parent)
    assert rc == ExitCode.OK, err
    for name in ("run_a", "run_b"):
        assert (parent / name / "meshes" / "water_00001.ply").is_file()
    empty = tmp_path / "empty"
    empty.mkdir()
    rc, _, err = run_mesh(capsys, empty)
    assert rc == ExitCode.SCENE and "holds no run" in err


def test_mesh_removes_the_temporary_files_a_killed_run_left(tmp_path, capsys):
    """A worker killed by SIGKILL cannot remove its temporary file; the next ``mesh`` (or
    ``render``) does, and only names of the shapes the writers make."""
    out = make_run(tmp_path)
    meshes = out / "meshes"
    meshes.mkdir(exist_ok=True)
    stale = [".water_00001.ab3d_5gh.ply", ".frame_00000.k2j9zqa1.json"]
    for name in stale + [".keep", "notes.txt"]:
        (meshes / name).write_text("x")
    assert run_mesh(capsys, out)[0] == ExitCode.OK
    left = {p.name for p in meshes.iterdir()}
    assert not left & set(stale)
    assert {".keep", "notes.txt"} <= left



def test_the_start_line_counts_frames_in_words(tmp_path, capsys):
    from sphsolid.cli import main

    out = make_run(tmp_path)
    assert main(["mesh", str(out), "--frames", "0", "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert f"sphsolid mesh: 1 frame of {out}" in err and "1 frame meshed" in err, err
    assert main(["mesh", str(out), "--frames", "0:2", "--jobs", "1", "--force"]) == 0
    assert f"sphsolid mesh: 2 frames of {out}" in capsys.readouterr().err
