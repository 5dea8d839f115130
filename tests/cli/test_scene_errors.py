"""Bad scene input through the command line: exit codes and one-line messages.

Every invalid scene must give exit code 3 (ExitCode.SCENE) and one line on stderr that names
the scene file and the key at fault, with no traceback. The runs are in-process through
``sphsolid.cli.main`` (captured with capsys), plus one real subprocess.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest

from sphsolid.cli import main
from sphsolid.errors import ExitCode

MATERIAL = """
[[materials]]
name = "water"
density = 1000.0
"""

BODY = """
[[bodies]]
name = "block"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.06, 0.06, 0.06]
"""

SIMULATION = """
[simulation]
end_time = 0.01
fps = 100
particle_spacing = 0.02
"""

CONTAINER = """
[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.1, 0.1, 0.1]
"""

PRESSURE = """
[physics.pressure]
"""


def scene_text(simulation=SIMULATION, container=CONTAINER, materials=MATERIAL, bodies=BODY,
               pressure=PRESSURE, extra=""):
    return "\n".join(textwrap.dedent(s) for s in (simulation, container, materials, bodies,
                                                    pressure, extra))


@pytest.fixture
def write(tmp_path):
    def _write(text, name="scene.toml"):
        p = tmp_path / name
        p.write_text(text, encoding="utf-8")
        return p
    return _write


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_scene_error(capsys, path, key, *fragments, argv=()):
    """validate -> exit 3, one stderr line naming the file and ``key``; returns the line."""
    rc, out, err = run_cli(capsys, "validate", path, *argv)
    assert rc == ExitCode.SCENE, (rc, out, err)
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    line = err.rstrip("\n")
    assert line.startswith("sphsolid: error: "), line
    assert str(path) in line, line
    if key is not None:
        assert f": {key}: " in line, line
    for frag in fragments:
        assert frag in line, line
    assert "Traceback" not in err
    assert "valid" not in out  # nothing of the validate report was printed
    return line


# --------------------------------------------------------------------------- the valid scene
def test_valid_scene_validates(write, capsys):
    path = write(scene_text())
    rc, out, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err
    assert err == ""
    assert f"{path}: valid" in out
    assert re.search(r"speed of sound\s+c = [0-9.]+ m/s", out), out
    assert re.search(r"time step\s+~[0-9.e+-]+ s, set by the \w+ limit", out), out
    # 0.01 s at 100 fps: frame 0 and frame 1, numbered as run's progress numbers them (1/1)
    assert re.search(r"frames\s+0 to 1: the start and 1 more \(100 fps over 0.01 s\)", out), out


def _moving_count(out):
    m = re.search(r"particles\s+(\d+) moving", out)
    assert m, out
    return int(m.group(1))


def test_set_particle_spacing_changes_count(write, capsys):
    path = write(scene_text())
    rc, out, _ = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK
    n_coarse = _moving_count(out)
    rc, out, _ = run_cli(capsys, "validate", path, "--set", "simulation.particle_spacing=0.01")
    assert rc == ExitCode.OK
    n_fine = _moving_count(out)
    assert "d = 0.01 m" in out
    # a 0.06 m cube: 3^3 sites at d = 0.02, 6^3 at d = 0.01
    assert (n_coarse, n_fine) == (27, 216)


def test_keys_lists_particle_spacing(capsys):
    rc, out, err = run_cli(capsys, "keys")
    assert rc == ExitCode.OK and err == ""
    lines = out.splitlines()
    assert any(l.startswith("simulation.particle_spacing [m]") for l in lines), out
    assert any(l.startswith("materials[].density [kg/m^3]") for l in lines), out


def test_usage_error_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["frobnicate"])
    assert exc.value.code == ExitCode.USAGE



def test_the_readme_tables_every_exit_code_and_no_other():
    """errors.ExitCode is the one table in code; the README's table lists the same codes."""
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    table = text.split("Exit codes:", 1)[1].split("\n\n", 2)[1]
    codes = [int(m) for m in re.findall(r"^\| (\d+) \|", table, flags=re.M)]
    assert codes == sorted(c.value for c in ExitCode), table


def test_the_surface_commands_do_not_import_the_cli():
    """mesh and render raise CommandErrors; they need nothing from cli (no import circle)."""
    code = "import sys, sphsolid.surface.commands; print('sphsolid.cli' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, PYTHONWARNINGS="ignore"))
    assert proc.returncode == 0 and proc.stdout.strip() == "False", proc.stderr


def test_version_is_the_package_s():
    """--version prints pyproject.toml's version (the one place it is written)."""
    import tomllib

    from sphsolid import __version__

    with open(Path(__file__).resolve().parents[2] / "pyproject.toml", "rb") as fh:
        assert __version__ == tomllib.load(fh)["project"]["version"]
    proc = subprocess.run([sys.executable, "-m", "sphsolid", "--version"], capture_output=True,
                          text=True, timeout=120, env=dict(os.environ, PYTHONWARNINGS="ignore"))
    assert proc.returncode == 0 and proc.stdout.strip() == f"sphsolid {__version__}", proc


def test_help_is_written_for_users(capsys):
    """``sphsolid --help`` says what the tool does and shows the first commands to type."""
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0
    assert "Simulate deformable solids in fluids" in out
    assert "sphsolid run scenes/duck_stream.toml" in out and "sphsolid mesh out/" in out
    assert "No physics here" not in out


@pytest.mark.parametrize("argv", [
    ["run", "scenes/duck_stream.toml", "--threads", "-4"],
    ["run", "scenes/duck_stream.toml", "--threads", "two"],
    ["mesh", "OUT", "--jobs", "-1"],
    ["mesh", "OUT", "--frames", "abc"],
    ["mesh", "OUT", "--frames", "3:x"],
    ["mesh", "OUT", "--frames", "5:2"],
    ["render", "OUT", "--frames", "4:4"],
    ["run", "scenes/duck_stream.toml", "--set", "simulation.end_time"],
    ["validate", "scenes/duck_stream.toml", "--set", "=0.5"],
    ["render", "OUT", "--antialias", "-1"],
    ["render", "OUT", "--antialias", "nan"],
    ["render", "OUT", "--width", "0"],
])
def test_bad_option_values_are_usage_errors(argv, capsys):
    """Option values that cannot mean anything are refused by the parser (exit 2, the
    option named), before any file is read: --threads -4 does not run on one thread,
    --jobs -1 does not run 'up to 2 jobs', --antialias -1 does not render, and --frames abc,
    an empty range (5:2) and a --set without KEY=VALUE are not exit 3, the invalid-scene
    code."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == ExitCode.USAGE
    err = capsys.readouterr().err
    assert f"argument {argv[2]}" in err and "Traceback" not in err, err


# --------------------------------------------------------------------------- bad keys and values
def test_unknown_top_level_key(write, capsys):
    path = write(scene_text(extra='[outptu]\ndir = "x"\n'))
    assert_scene_error(capsys, path, "outptu", "unknown key", "did you mean 'output'")


def test_unknown_top_level_scalar_key(write, capsys):
    path = write("colour = 3\n" + scene_text())
    assert_scene_error(capsys, path, "colour", "unknown key")


def test_misspelled_nested_key(write, capsys):
    sim = SIMULATION.replace("particle_spacing", "partical_spacing")
    path = write(scene_text(simulation=sim))
    assert_scene_error(capsys, path, "simulation.partical_spacing", "unknown key",
                       "did you mean 'particle_spacing'")


def test_misspelled_key_in_array_of_tables(write, capsys):
    path = write(scene_text(materials=MATERIAL.replace("density", "densty")))
    assert_scene_error(capsys, path, r"materials[0].densty", "did you mean 'density'")


def test_wrong_type(write, capsys):
    sim = SIMULATION.replace("end_time = 0.01", 'end_time = "0.01"')
    path = write(scene_text(simulation=sim))
    assert_scene_error(capsys, path, "simulation.end_time", "expected a number")


def test_wrong_vector_length(write, capsys):
    path = write(scene_text(bodies=BODY.replace("upper = [0.06, 0.06, 0.06]", "upper = [0.06, 0.06]")))
    assert_scene_error(capsys, path, "bodies[0].upper", "expected a list of 3")


def test_negative_density(write, capsys):
    path = write(scene_text(materials=MATERIAL.replace("1000.0", "-1000.0")))
    assert_scene_error(capsys, path, "materials[0].density", "must be > 0", "-1000")


def test_out_of_range_number(write, capsys):
    path = write(scene_text(extra="[simulation.time_step]\ncfl = 1.5\n"))
    assert_scene_error(capsys, path, "simulation.time_step.cfl", "must be <= 1")


def test_bad_choice(write, capsys):
    path = write(scene_text(simulation=SIMULATION + 'kernel = "cubix"\n'))
    assert_scene_error(capsys, path, "simulation.kernel", "'cubix'", "did you mean 'cubic'")


def test_missing_required_key(write, capsys):
    path = write(scene_text(bodies=BODY.replace('material = "water"\n', "")))
    assert_scene_error(capsys, path, "bodies[0].material", "missing required key")


def test_unknown_material(write, capsys):
    path = write(scene_text(bodies=BODY.replace('material = "water"', 'material = "watr"')))
    assert_scene_error(capsys, path, "bodies[0].material", "unknown material 'watr'",
                       "did you mean 'water'")


def test_broken_toml(write, capsys):
    # "particle_spacing 0.02": the '=' is missing (line 5 of the file)
    sim = SIMULATION.replace("particle_spacing = 0.02", "particle_spacing 0.02")
    path = write(scene_text(simulation=sim))
    assert path.read_text().splitlines()[4] == "particle_spacing 0.02"
    assert_scene_error(capsys, path, None, "not valid TOML", "line 5")


def test_missing_scene_file(tmp_path, capsys):
    path = tmp_path / "absent.toml"
    rc, _, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.SCENE
    assert err.count("\n") == 1 and str(path) in err and "no such scene file" in err


def test_set_bad_key(write, capsys):
    """A fault in a --set value is named as that --set, not as a key of the file."""
    path = write(scene_text())
    assert_scene_error(capsys, path, "simulation.ned_time", "unknown key",
                       "did you mean 'end_time'", "(given by --set simulation.ned_time=1)",
                       argv=("--set", "simulation.ned_time=1"))


def test_set_bad_value(write, capsys):
    path = write(scene_text())
    assert_scene_error(capsys, path, "simulation.fps", "must be > 0",
                       "(given by --set simulation.fps=-3)", argv=("--set", "simulation.fps=-3"))
    line = assert_scene_error(capsys, path, "materials[0].density", "must be > 0",
                              "(given by --set materials[0].density=-5)",
                              argv=("--set", "simulation.fps=30", "--set",
                                    "materials[0].density=-5"))
    assert "simulation.fps=30" not in line



@pytest.mark.parametrize("override, fragment", [
    ("simulation.end_time.x=1", "simulation.end_time is the value 0.01, not a table"),
    ('materials.name="x"', "materials is a list, not a table: it has no key 'name' "
                           "(write materials[N].name)"),
    ("materials[3].name=\"x\"", "index 3 is out of range (materials has 1 entries)"),
    ("simulation[0]=1", "simulation is a table, not a list"),
    ("simulation.end_time=1\n[x]", "is more than one TOML value"),
])
def test_set_through_a_value_says_what_is_there(write, capsys, override, fragment):
    """A --set path through a value, a list read as a table (or the reverse), or a value
    with a TOML table after it (a pasted newline, whose rest must not be dropped silently):
    one line that says what is there, not Python's words ("'float' object does not support
    item assignment", "list indices must be integers or slices, not str"), nor exit 0."""
    path = write(scene_text())
    assert_scene_error(capsys, path, f"--set {override}".replace("\n", "\\n"), fragment,
                       argv=("--set", override))


def test_set_without_equals(write, capsys):
    """On the command line the parser refuses it (exit 2, the usage-error code, before the
    scene is read); through the API, load_scene names the --set in a SceneError."""
    from sphsolid.scene import SceneError, load_scene

    path = write(scene_text())
    with pytest.raises(SystemExit) as exc:
        main(["validate", str(path), "--set", "simulation.fps"])
    assert exc.value.code == ExitCode.USAGE
    assert "expected KEY=VALUE" in capsys.readouterr().err
    with pytest.raises(SceneError, match=r"--set simulation\.fps.*key=value"):
        load_scene(path, ["simulation.fps"])


# --------------------------------------------------------------------------- meshes
def mesh_body(file):
    return textwrap.dedent(f"""
    [[bodies]]
    name = "blob"
    material = "water"
    shape = "mesh"
    file = "{file}"
    """)


CUBE_V = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
# outward-wound quads of the unit cube, split into triangles (OBJ indices are 1-based)
CUBE_QUADS = [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (2, 3, 7, 6), (3, 4, 8, 7), (4, 1, 5, 8)]


def cube_obj(scale, offset, drop_last_face=False):
    lines = [f"v {offset + scale * x} {offset + scale * y} {offset + scale * z}" for x, y, z in CUBE_V]
    quads = CUBE_QUADS[:-1] if drop_last_face else CUBE_QUADS
    for a, b, c, d in quads:
        lines += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    return "\n".join(lines) + "\n"


def test_valid_mesh_body_validates(write, capsys):
    """Control for the mesh cases: a closed cube, path relative to the scene file."""
    write(cube_obj(0.06, 0.0), "cube.obj")
    path = write(scene_text(bodies=mesh_body("cube.obj")))
    rc, out, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err
    assert _moving_count(out) == 27


def test_missing_mesh_file(write, capsys):
    path = write(scene_text(bodies=mesh_body("nope.obj")))
    assert_scene_error(capsys, path, "bodies[0].file", "nope.obj", "does not exist")


def test_empty_mesh_file(write, capsys):
    write("", "empty.obj")
    path = write(scene_text(bodies=mesh_body("empty.obj")))
    assert_scene_error(capsys, path, "bodies[0].file", "empty.obj", "is empty")


def test_single_triangle_mesh(write, capsys):
    write("v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n", "tri.obj")
    path = write(scene_text(bodies=mesh_body("tri.obj")))
    assert_scene_error(capsys, path, "bodies[0].file", "tri.obj", "not closed")


def test_open_box_mesh(write, capsys):
    write(cube_obj(0.06, 0.0, drop_last_face=True), "open.obj")
    path = write(scene_text(bodies=mesh_body("open.obj")))
    assert_scene_error(capsys, path, "bodies[0].file", "open.obj", "not closed")



def test_mesh_with_a_vertex_at_1e300_is_refused_quietly(write, capsys):
    """A closed cube with one corner moved to 1e300: one line naming the file, exit 3, and
    none of numpy's overflow warnings on stderr (about ten lines of RuntimeWarning
    otherwise), and the mesh not accepted."""
    text = cube_obj(0.06, 0.0).splitlines()
    text[7] = "v 1e300 1e300 1e300"
    write("\n".join(text) + "\n", "far.obj")
    path = write(scene_text(bodies=mesh_body("far.obj")))
    assert_scene_error(capsys, path, "bodies[0].file", "far.obj", "not finite or farther")


# --------------------------------------------------------------------------- geometry
def test_overlapping_bodies(write, capsys):
    second = textwrap.dedent("""
    [[bodies]]
    name = "slab"
    material = "water"
    shape = "box"
    lower = [0.04, 0.0, 0.0]
    upper = [0.1, 0.06, 0.06]
    """)
    path = write(scene_text(bodies=BODY + second))
    assert_scene_error(capsys, path, "bodies[1]", "'block'", "'slab'", "overlaps")


JELLY = """
[[materials]]
name = "jelly"
kind = "solid"
density = 1200.0
youngs_modulus = 1.0e5

[physics.elasticity]
"""


def jelly_box(name, lower, upper):
    return textwrap.dedent(f"""
    [[bodies]]
    name = "{name}"
    material = "jelly"
    shape = "box"
    lower = {lower}
    upper = {upper}
    """)


def test_overlapping_solids_are_refused(write, capsys):
    """Two solids sharing sites are refused as two fluids are, inside a fluid or not."""
    solids = (jelly_box("cube", [0.0, 0.0, 0.0], [0.04, 0.04, 0.04])
              + jelly_box("brick", [0.02, 0.0, 0.0], [0.06, 0.04, 0.04]))
    path = write(scene_text(bodies=BODY + solids, extra=JELLY))
    assert_scene_error(capsys, path, "bodies[2]", "'brick'", "'cube'", "overlaps",
                       "(4 shared particle sites)")


def test_a_solid_inside_the_water_carves_it(write, capsys):
    """A solid that overlaps a fluid body is valid, in either order, and validate's body
    lines count the carved fluid: the 27 sites of the water less the cube's 8."""
    cube = jelly_box("cube", [0.0, 0.0, 0.0], [0.04, 0.04, 0.04])
    for bodies in (BODY + cube, cube + BODY):
        path = write(scene_text(bodies=bodies, extra=JELLY))
        rc, out, err = run_cli(capsys, "validate", path)
        assert rc == ExitCode.OK, err
        assert _moving_count(out) == 27
        assert re.search(r"body 'block'\s+fluid\s+'water'\s+19 particles", out), out
        assert re.search(r"body 'cube'\s+solid\s+'jelly'\s+8 particles", out), out


def test_touching_bodies_are_fine(write, capsys):
    """Control for the overlap case: boxes that share a face claim no common lattice site."""
    second = textwrap.dedent("""
    [[bodies]]
    name = "slab"
    material = "water"
    shape = "box"
    lower = [0.06, 0.0, 0.0]
    upper = [0.1, 0.06, 0.06]
    """)
    path = write(scene_text(bodies=BODY + second))
    rc, _, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err


def test_body_outside_container(write, capsys):
    path = write(scene_text(bodies=BODY.replace("upper = [0.06, 0.06, 0.06]",
                                                "upper = [0.06, 0.06, 0.14]")))
    assert_scene_error(capsys, path, "bodies[0]", "'block'", "outside the container")


# --------------------------------------------------------------------------- a real process
def test_subprocess_validate_no_traceback(write):
    sim = SIMULATION.replace("particle_spacing", "partical_spacing")
    path = write(scene_text(simulation=sim))
    proc = subprocess.run([sys.executable, "-m", "sphsolid", "validate", str(path)],
                          capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONWARNINGS="ignore"))
    assert proc.returncode == ExitCode.SCENE, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert str(path) in lines[0] and "simulation.partical_spacing" in lines[0]
    assert "did you mean 'particle_spacing'" in lines[0]
    assert proc.stdout == ""


# --------------------------------------------------------------------------- output folder
@pytest.fixture
def restore_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_out_that_is_a_file(write, tmp_path, capsys, restore_threads):
    """--out naming a file: exit 5 and a line that says so (not '[Errno 17] File
    exists'); the file is left as it was."""
    path = write(scene_text())
    out = tmp_path / "afile"
    out.write_text("mine")
    for extra in ((), ("--resume",), ("--overwrite",)):
        rc, _, err = run_cli(capsys, "run", path, "--out", out, "--quiet", *extra)
        assert rc == ExitCode.OUTPUT
        assert err.count("\n") == 1 and "is a file, not a folder" in err and str(out) in err
    assert out.read_text() == "mine"


def test_run_into_folder_holding_a_run(write, tmp_path, capsys, restore_threads):
    path = write(scene_text())
    out = tmp_path / "out"
    rc, _, err = run_cli(capsys, "run", path, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.OK, err
    run_json = out / "run.json"
    before = run_json.read_bytes()
    json.loads(before)  # a real run record
    stamp = run_json.stat().st_mtime_ns

    rc, _, err = run_cli(capsys, "run", path, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.OUTPUT
    assert err.count("\n") == 1 and "already holds a run" in err and str(out) in err
    assert "Traceback" not in err
    assert run_json.read_bytes() == before
    assert run_json.stat().st_mtime_ns == stamp



def test_run_into_a_folder_holding_the_user_s_files(write, tmp_path, capsys, restore_threads):
    """A folder that is not a run but holds files of a run's names (the user's own
    scene.toml and walls.vtu): exit 5 and the files kept, unless --overwrite; the scene
    being run is never overwritten, not even with --overwrite; neither file is replaced
    silently."""
    out = tmp_path / "mine"
    (out / "meshes").mkdir(parents=True)  # the user's own meshes, as scenes/ holds
    (out / "meshes" / "duck.obj").write_text("v 0 0 0\n")
    own = out / "scene.toml"
    own.write_text(scene_text() + "# my notes\n", encoding="utf-8")
    (out / "walls.vtu").write_text("mine")
    rc, _, err = run_cli(capsys, "run", write(scene_text()), "--out", out, "--quiet")
    assert rc == ExitCode.OUTPUT and err.count("\n") == 1, err
    assert "not a run folder" in err and "scene.toml" in err and "walls.vtu" in err
    for extra in ((), ("--overwrite",)):
        rc, _, err = run_cli(capsys, "run", own, "--out", out, "--quiet", *extra)
        assert rc == ExitCode.OUTPUT and "scene being run" in err, err
    assert own.read_text(encoding="utf-8").endswith("# my notes\n")
    assert (out / "walls.vtu").read_text() == "mine"
    rc, _, err = run_cli(capsys, "run", write(scene_text()), "--out", out, "--quiet",
                         "--overwrite", "--threads", "1")
    assert rc == ExitCode.OK, err
    assert json.loads((out / "run.json").read_text())["status"] == "completed"
    # a folder that was not a run keeps its own meshes/ (only a run's are replaced)
    assert (out / "meshes" / "duck.obj").read_text() == "v 0 0 0\n"
    # a run's own resolved scene.toml may be run again in its folder
    rc, _, err = run_cli(capsys, "run", own, "--out", out, "--quiet", "--overwrite",
                         "--threads", "1")
    assert rc == ExitCode.OK, err


def test_overwrite_replaces_the_run_s_meshes_and_pictures_too(write, tmp_path, capsys,
                                                             restore_threads):
    """``--overwrite`` replaces a run with its ``meshes/`` and ``render/``: they show the
    run replaced (a shorter new run keeps none of the old run's meshes of the frames
    beyond its end)."""
    path = write(scene_text())
    out = tmp_path / "out"
    assert run_cli(capsys, "run", path, "--out", out, "--quiet", "--threads", "1")[0] == ExitCode.OK
    for folder, names in (("meshes", ("frame_00007.json", "water_00007.ply",
                                       ".duck_00007.ab12cd34.inc")),
                          ("render", ("frame_00007.png", "frame_00007.pov", "video.mp4"))):
        (out / folder).mkdir()
        for n in names:
            (out / folder / n).write_text("x")
    (out / "render" / "notes.txt").write_text("mine")  # not a name sphsolid writes: kept
    rc, _, err = run_cli(capsys, "run", path, "--out", out, "--quiet", "--threads", "1",
                         "--overwrite")
    assert rc == ExitCode.OK, err
    assert not (out / "meshes").exists()
    assert [p.name for p in (out / "render").iterdir()] == ["notes.txt"]


def test_an_empty_output_dir_and_a_reused_emitter_name_are_refused(write, capsys):
    """``output.dir = ""`` would write into the working folder; an emitter sharing a body's
    or another emitter's name would make run.json's reports ambiguous."""
    assert_scene_error(capsys, write(scene_text()), "output.dir", "does not name a folder",
                       argv=("--set", 'output.dir=""'))
    tap = textwrap.dedent("""
    [[emitters]]
    name = "{name}"
    material = "water"
    center = [0.05, 0.05, 0.09]
    radius = 0.02
    speed = 1.0
    max_particles = 100
    """)
    for extra, key in ((tap.format(name="block"), "emitters[0].name"),
                       (tap.format(name="a") + tap.format(name="a"), "emitters[1].name")):
        assert_scene_error(capsys, write(scene_text(extra=extra)), key, "already")



def test_a_run_s_files_are_readable_by_others(write, tmp_path, capsys, restore_threads):
    """Every file a run and ``mesh`` write gets the umask's usual mode (rw-r--r-- under
    022), not the temporary file's private 0600: frames, run.json, scene.toml and the
    checkpoint included."""
    import stat

    from sphsolid.io.files import FILE_MODE

    old = os.umask(0o022)
    try:
        out = tmp_path / "out"
        rc, _, err = run_cli(capsys, "run", write(scene_text()), "--out", out, "--quiet",
                             "--threads", "1")
        assert rc == ExitCode.OK, err
        assert main(["mesh", str(out), "--frames", "0", "--jobs", "1", "--quiet"]) == ExitCode.OK
    finally:
        os.umask(old)
    files = [p for p in out.rglob("*") if p.is_file()]
    assert len(files) > 6 and (out / "checkpoint.npz") in files
    assert any(p.suffix == ".ply" for p in files)
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == FILE_MODE, p
    assert FILE_MODE & stat.S_IROTH



SOLID = """
[[materials]]
name = "rubber"
kind = "solid"
density = 1100.0
youngs_modulus = 1.0e5

[[bodies]]
name = "rod"
material = "rubber"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.08, 0.02, 0.02]
hold_lower = {lo}
hold_upper = {hi}

[physics.elasticity]
"""


@pytest.mark.parametrize("lo, hi, key, fragment", [
    ("[0.05, 0.0, 0.0]", "[0.0, 0.1, 0.1]", "bodies[0].hold_upper", "must exceed"),
    ("[0.0, 0.0, 0.0]", "[0.005, 0.005, 0.005]", "bodies[0].hold_lower", "holds none"),
    ("[0.5, 0.5, 0.5]", "[0.6, 0.6, 0.6]", "bodies[0].hold_lower", "holds none"),
])
def test_a_hold_region_that_holds_nothing_is_refused(write, capsys, lo, hi, key, fragment):
    """A clamp must clamp something (an empty or inverted hold region, if accepted, lets
    the solid fall freely); ``validate`` reports how many particles a clamp holds."""
    text = scene_text(materials=SOLID.format(lo=lo, hi=hi), bodies="", pressure="")
    assert_scene_error(capsys, write(text), key, fragment)
    text = scene_text(materials=SOLID.format(lo="[0.0, 0.0, 0.0]", hi="[0.04, 0.02, 0.02]"),
                      bodies="", pressure="")
    rc, out, err = run_cli(capsys, "validate", write(text))
    assert rc == ExitCode.OK, err
    assert "4 particles" in out and "; 2 held" in out  # sites at x = 0.01 and 0.03 m


def test_scene_too_large_for_memory_is_refused_before_allocating(tmp_path, capsys):
    """A spacing that would need far more memory than the machine has: exit 3, one line."""
    from sphsolid.cli import main
    from sphsolid.errors import ExitCode

    p = tmp_path / "huge.toml"
    p.write_text(
        "[simulation]\nparticle_spacing = 0.0001\n[container]\nupper = [1.0, 1.0, 1.0]\n"
        "[[materials]]\nname = \"water\"\n[[bodies]]\nname = \"b\"\nmaterial = \"water\"\n"
        "shape = \"box\"\nlower = [0, 0, 0]\nupper = [0.5, 0.5, 0.5]\n[physics.pressure]\n")
    assert main(["validate", str(p)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulation.particle_spacing" in err[0] and "GiB" in err[0]


def test_emitter_budget_too_large_for_memory_is_refused(write, capsys):
    """The particle storage is sized for the emitters' budgets at once: they count too."""
    emitter = textwrap.dedent("""
    [[emitters]]
    name = "tap"
    material = "water"
    center = [0.05, 0.05, 0.09]
    radius = 0.02
    speed = 1.0
    max_particles = 100000000
    """)
    path = write(scene_text(extra=emitter))
    assert_scene_error(capsys, path, "simulation.particle_spacing", "GiB", "emitter budgets")



def _nozzle(center, direction=(0.0, 0.0, -1.0), radius=0.02, start=0.0):
    return textwrap.dedent(f"""
    [[emitters]]
    name = "tap"
    material = "water"
    center = {list(center)}
    direction = {list(direction)}
    radius = {radius}
    start = {start}
    speed = 1.0
    max_particles = 1000
    """)


@pytest.mark.parametrize("nozzle, key, fragment", [
    # the disc (in the y-z plane) reaches the top wall: z up to 0.12 m in a 0.1 m box
    (_nozzle((0.05, 0.05, 0.08), (1.0, 0.0, 0.0), 0.04), "emitters[0].radius", "upper z face"),
    # the centre itself within d/2 of the x wall
    (_nozzle((0.095, 0.05, 0.08)), "emitters[0].center", "upper x face"),
    # on the lid's inner layer, pointing out through it
    (_nozzle((0.05, 0.05, 0.09), (0.0, 0.0, 1.0)), "emitters[0].direction", "one spacing ahead"),
    # inside the block (0 ... 0.06 m) at t = 0
    (_nozzle((0.03, 0.03, 0.03)), "emitters[0].center", "inside a body"),
])
def test_nozzle_in_a_wall_or_a_body_is_refused(write, capsys, nozzle, key, fragment):
    """Every particle a nozzle places (its disc and the layer one spacing ahead) must start
    d/2 inside the container, and a nozzle starting at t = 0 not inside a body. A check
    of the centre alone is not enough: a disc reaching into a wall would pass
    ``validate`` and ``run`` would stop at its first step as unstable (exit 4), and a
    nozzle inside a body injects particles into it (14% compression)."""
    path = write(scene_text(extra=nozzle))
    assert_scene_error(capsys, path, key, fragment)


@pytest.mark.parametrize("nozzle", [
    _nozzle((0.05, 0.05, 0.09)),  # on the lid's inner layer, pointing down
    _nozzle((0.03, 0.03, 0.07)),  # just above the block
    _nozzle((0.03, 0.03, 0.03), start=0.05),  # inside the block, but later
])
def test_nozzles_that_place_particles_in_free_space_are_accepted(write, capsys, nozzle):
    rc, out, err = run_cli(capsys, "validate", write(scene_text(extra=nozzle)))
    assert rc == ExitCode.OK, err


def test_huge_mesh_is_refused_without_sampling_its_bounding_box(write, capsys):
    """A mesh scaled far beyond the container is refused from its bounding box, before any
    lattice site is made (sampled, it would need hundreds of GiB)."""
    write(cube_obj(1.0, 0.0), "cube.obj")
    text = scene_text(bodies=mesh_body("cube.obj") + "scale = 1.0e9\n")
    path = write(text)
    assert_scene_error(capsys, path, "bodies[0].scale", "1e+09 m across")


def test_mesh_in_millimetres_gets_a_hint_about_scale(write, capsys):
    """A 6 cm cube exported in millimetres (coordinates 0-60) in a 10 cm container is read
    as 60 m across: the message names the scale key and the factor that fixes it."""
    write(cube_obj(60.0, 0.0), "cube_mm.obj")
    path = write(scene_text(bodies=mesh_body("cube_mm.obj")))
    assert_scene_error(capsys, path, "bodies[0].scale", "600 times the container",
                       "scale = 0.001")
    path = write(scene_text(bodies=mesh_body("cube_mm.obj") + "scale = 0.001\n"))
    rc, out, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err
    assert _moving_count(out) == 27  # the same cube as test_valid_mesh_body_validates


def test_mesh_a_little_larger_than_the_container_is_outside_it(write, capsys):
    write(cube_obj(0.15, 0.0), "cube.obj")
    path = write(scene_text(bodies=mesh_body("cube.obj")))
    assert_scene_error(capsys, path, "bodies[0]", "outside the container")


# --------------------------------------------------------------------------- surface tension
DROPLET = Path(__file__).resolve().parents[2] / "scenes" / "droplet.toml"
RAIN = Path(__file__).resolve().parents[2] / "scenes" / "duck_rain.toml"


@pytest.mark.parametrize("scene, sets, key, fragment", [
    (DROPLET, ["materials[0].surface_tension=-1"], "materials[0].surface_tension", ">= 0.0"),
    (DROPLET, ["physics.surface_tension.model='paper'"], "physics.surface_tension.model",
     "did you mean"),
    (DROPLET, ["materials[0].surface_tension=0"], "physics.surface_tension",
     "every coefficient is 0"),
    (RAIN, ["physics.surface_tension.pairs[0].materials=['water', 'duk']"],
     "physics.surface_tension.pairs[0].materials[1]", "did you mean 'duck'"),
    (RAIN, ["physics.surface_tension.pairs[0].materials=['water', 'water']"],
     "physics.surface_tension.pairs[0].materials", "two different materials"),
    (RAIN, ["physics.surface_tension.model='mueller2003'"], "physics.surface_tension.pairs[0]",
     "single-phase"),
    (DROPLET, ["bodies[0].semi_axes=[0.01, 0, 0.01]"], "bodies[0].semi_axes", "> 0 m"),
    (DROPLET, ["physics.pressure.multiphase='same'"], "physics.pressure.multiphase",
     "is not one of 'same_sound_speed', 'same_stiffness'"),
    (DROPLET, ["physics.pressure.interface='weighted'"], "physics.pressure.interface",
     "is not one of 'mean', 'density_weighted'"),
])
def test_surface_tension_and_ellipsoid_keys_refused_in_one_line(capsys, scene, sets, key,
                                                                fragment):
    argv = [a for s in sets for a in ("--set", s)]
    assert_scene_error(capsys, scene, key, fragment, argv=argv)


# --------------------------------------------------------------------------- meaningless physics
def test_fluid_without_pressure_is_refused(write, capsys):
    """Nothing but the pressure force keeps a fluid's particles apart: a fluid body in a
    scene without [physics.pressure] would fall through itself and end with exit 0."""
    path = write(scene_text(pressure=""))
    assert_scene_error(capsys, path, "physics.pressure", "bodies[0]", "falls through itself")


def test_fluid_emitter_without_pressure_is_refused(write, capsys):
    solid = """
    [[materials]]
    name = "jelly"
    kind = "solid"
    density = 1000.0
    youngs_modulus = 1e5
    poisson_ratio = 0.3
    """
    tap = """
    [[emitters]]
    name = "tap"
    material = "water"
    center = [0.05, 0.05, 0.08]
    direction = [0.0, 0.0, -1.0]
    radius = 0.02
    speed = 1.0
    max_particles = 100
    """
    path = write(scene_text(materials=MATERIAL + solid, bodies=BODY.replace('"water"', '"jelly"'),
                            pressure="", extra=tap + "\n[physics.elasticity]\n"))
    assert_scene_error(capsys, path, "physics.pressure", "emitters[0]")


def test_solid_without_pressure_is_valid(write, capsys):
    """A scene of solids alone may leave the pressure out (elasticity holds them)."""
    solid = """
    [[materials]]
    name = "jelly"
    kind = "solid"
    density = 1000.0
    youngs_modulus = 1e5
    poisson_ratio = 0.3
    """
    path = write(scene_text(materials=solid, bodies=BODY.replace('"water"', '"jelly"'),
                            pressure="", extra="[physics.elasticity]\n"))
    rc, out, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err


def test_a_colour_outside_0_to_1_is_refused(write, capsys):
    material = MATERIAL + "color = [0.2, 1.5, 0.0]\n"
    path = write(scene_text(materials=material))
    assert_scene_error(capsys, path, "materials[0].color", "between 0 and 1", "1.5")
    path = write(scene_text(materials=MATERIAL + "color = [0.2, 0.5, 0.0]\n"))
    rc, out, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err


# --------------------------------------------------------------------------- open domains
def _duck_stream_with(**tap):
    import tomllib

    text = (Path(__file__).resolve().parents[2] / "scenes" / "duck_stream.toml").read_text()
    data = tomllib.loads(text)
    data["emitters"][0].update(tap)
    data["bodies"][0]["file"] = str((Path(__file__).resolve().parents[2] / "scenes" /
                                     data["bodies"][0]["file"]))
    return data


@pytest.mark.parametrize("tap, face", [
    ({"direction": [0.0, 0.0, 1.0]}, "upper z face (z = 0.6 m)"),  # 1 m/s up rises 5 cm
    ({"direction": [1.0, 0.0, 0.0], "speed": 3.0}, "upper x face (x = 0.3 m)"),
])
def test_a_jet_that_leaves_an_open_domain_is_pointed_out(write, capsys, tap, face):
    """A floor container's sides and top are not walls: a jet that reaches them leaves the
    domain there (outflow). validate says so, naming the emitter and the face."""
    import tomli_w

    data = _duck_stream_with(**tap)
    if tap["direction"][2] > 0:  # aimed up from 2 cm below the top: it rises through it
        data["emitters"][0]["center"] = [0.0, 0.0, 0.58]
    rc, out, err = run_cli(capsys, "validate", write(tomli_w.dumps(data)))
    assert rc == ExitCode.OK, err
    notes = [ln for ln in out.splitlines() if ln.startswith("note")]
    assert len(notes) == 1 and "emitters[0] 'tap'" in notes[0] and face in notes[0], out
    # in a closed box the same jet meets a wall: no note
    data["container"]["type"] = "box"
    rc, out, err = run_cli(capsys, "validate", write(tomli_w.dumps(data), "box.toml"))
    assert not [ln for ln in out.splitlines() if ln.startswith("note")], out


def test_a_jet_that_lands_inside_an_open_domain_gets_no_note(write, capsys):
    import tomli_w

    rc, out, err = run_cli(capsys, "validate", write(tomli_w.dumps(_duck_stream_with())))
    assert rc == ExitCode.OK, err
    assert "note" not in out


def test_validate_prints_each_emitter_s_flux(capsys):
    """duck_stream's tap (R = 0.03 m, 1 m/s): rho0 pi R^2 v = 2.827 kg/s staggered; the
    layered pattern's 29 lattice sites per d / v give 2.9 kg/s."""
    scene = Path(__file__).resolve().parents[2] / "scenes" / "duck_stream.toml"
    rc, out, err = run_cli(capsys, "validate", scene)
    assert rc == ExitCode.OK, err
    assert re.search(r"emitter 'tap' +staggered +29 sites, 2\.827 kg/s", out), out
    rc, out, err = run_cli(capsys, "validate", scene, "--set", "emitters[0].pattern=layers")
    assert re.search(r"emitter 'tap' +layers +29 sites, 2\.9 kg/s", out), out


def test_validate_s_memory_estimate_counts_the_emitter_budgets(write, capsys):
    """The memory validate prints is the run's largest: with every particle an emitter
    may add, not only the bodies' at t = 0."""
    tap = """
    [[emitters]]
    name = "tap"
    material = "water"
    center = [0.05, 0.05, 0.08]
    direction = [0.0, 0.0, -1.0]
    radius = 0.02
    speed = 1.0
    max_particles = {budget}
    """
    mib = []
    for budget in (10, 1_000_000):
        path = write(scene_text(extra=tap.format(budget=budget)), f"tap{budget}.toml")
        rc, out, err = run_cli(capsys, "validate", path)
        assert rc == ExitCode.OK, err
        mib.append(float(re.search(r"memory\s+~([0-9.]+) MiB", out).group(1)))
    # a million particles take at least 100 bytes each (positions, velocities, forces)
    assert mib[1] - mib[0] > 1_000_000 * 100 / 2 ** 20


def test_validate_estimates_the_wall_time_on_request(write, capsys):
    path = write(scene_text())
    rc, out, err = run_cli(capsys, "validate", path)
    assert rc == ExitCode.OK, err
    assert re.search(r"wall time\s+--estimate times a few steps", out), out
    rc, out, err = run_cli(capsys, "validate", path, "--estimate", "--threads", "1")
    assert rc == ExitCode.OK, err
    m = re.search(r"wall time\s+~([0-9.]+) (s|min|h) wall at 1 thread \(an estimate: "
                  r"(\d+) steps, ([0-9.e+]+) particle-steps x ([0-9.e+-]+) us each", out)
    assert m, out
    assert float(m.group(1)) > 0 and int(m.group(3)) >= 1
