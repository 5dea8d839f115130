"""Property-based bad input: mutated scene files either load or are refused in one line.

Hypothesis mutates three valid scenes (a fluid one, a held elastic solid under an
emitter, a mesh body): values replaced by wrong types, negative, tiny, huge and
non-finite numbers, random strings and lists; keys and whole sections deleted; unknown and
misspelled keys added; the TOML text cut, or a character inserted or deleted; random
``--set`` overrides. Every case must either load and assemble (``load_scene`` +
``assemble`` + the passes and time-step estimate ``validate`` prints) or raise a
:class:`SceneError` whose message is one line that names the file and the key (empty only
for a file that is not TOML at all). Anything else (a traceback) fails the test.

The examples are derandomized (the same ones every run) and bounded: 300 in-process, plus
a few through ``sphsolid validate`` in a real process (exit code 3, one stderr line, no
traceback). A scene that loads but would assemble more than 60,000 particles is counted
as loaded without being assembled (it would take seconds, not a bug). The tally is printed
(``pytest -s tests/cli/test_scene_fuzz.py``).
"""
from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import tomllib
from collections import Counter
from types import SimpleNamespace

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphsolid import cli
from sphsolid.assemble import assemble, estimate_particles
from sphsolid.errors import ExitCode
from sphsolid.scene import SceneError, load_scene

FLUID = """
[simulation]
end_time = 0.01
fps = 100
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]
[simulation.time_step]
cfl = 0.4
max = 0.005
[output]
dir = "out"
[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.2, 0.2]
layers = 2
[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-6
[[bodies]]
name = "block"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.06, 0.06, 0.06]
[[bodies]]
name = "drop"
material = "water"
shape = "sphere"
center = [0.14, 0.14, 0.12]
radius = 0.04
velocity = [0.0, 0.0, -1.0]
[physics.pressure]
eos = "tait"
speed_factor = 10.0
[physics.viscosity]
[physics.artificial_viscosity]
alpha = 0.05
"""

SOLID = """
[simulation]
end_time = 0.02
fps = 50
particle_spacing = 0.02
[container]
type = "floor"
lower = [-0.1, -0.1, 0.0]
upper = [0.1, 0.1, 0.2]
[[materials]]
name = "water"
density = 1000.0
[[materials]]
name = "jelly"
kind = "solid"
density = 2000.0
youngs_modulus = 2.0e5
poisson_ratio = 0.3
[[bodies]]
name = "beam"
material = "jelly"
shape = "box"
lower = [-0.06, -0.02, 0.04]
upper = [0.06, 0.02, 0.08]
hold_lower = [-0.06, -0.02, 0.04]
hold_upper = [-0.04, 0.02, 0.08]
[[emitters]]
name = "tap"
material = "water"
center = [0.0, 0.0, 0.16]
direction = [0.0, 0.0, -1.0]
radius = 0.02
speed = 1.0
max_particles = 100
[physics.pressure]
eos = "linear"
[physics.elasticity]
kernel_correction = true
"""

MESH = """
[simulation]
end_time = 0.01
fps = 100
particle_spacing = 0.02
[container]
lower = [0.0, 0.0, 0.0]
upper = [0.1, 0.1, 0.1]
[[materials]]
name = "water"
density = 1000.0
[[bodies]]
name = "cube"
material = "water"
shape = "mesh"
file = "cube.obj"
scale = 0.06
translate = [0.0, 0.0, 0.0]
[physics.pressure]
"""

DROP = """
[simulation]
end_time = 0.01
fps = 100
particle_spacing = 0.002
support_ratio = 2.5
gravity = [0.0, 0.0, 0.0]
[container]
type = "none"
lower = [-0.02, -0.02, -0.02]
upper = [0.02, 0.02, 0.02]
[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-6
surface_tension = 0.0728
[[materials]]
name = "oil"
density = 800.0
surface_tension = 0.03
[[bodies]]
name = "drop"
material = "water"
shape = "ellipsoid"
center = [0.0, 0.0, 0.0]
semi_axes = [0.008, 0.006, 0.006]
[[bodies]]
name = "film"
material = "oil"
shape = "box"
lower = [-0.01, -0.01, 0.008]
upper = [0.01, 0.01, 0.012]
[physics.pressure]
speed_of_sound = 3.0
[physics.viscosity]
[physics.surface_tension]
model = "paper_eq10"
[[physics.surface_tension.pairs]]
materials = ["water", "oil"]
coefficient = 0.02
"""

BASES = {"fluid": FLUID, "solid": SOLID, "mesh": MESH, "drop": DROP}

CUBE = """v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 4 3\nf 1 3 2\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7
f 4 1 5\nf 4 5 8
"""
OPEN_CUBE = CUBE.rsplit("f 4 1 5", 1)[0]

MAX_ASSEMBLED = 60_000

# values that break types and ranges: wrong types, signs, magnitudes, non-finite numbers
NASTY_NUMBERS = [0, -1, 1, 0.0, -0.0, -1e-300, 1e-300, 5e-324, 1e-5, 1e5, 1e30, -1e30,
                 1e300, 1.7e308, 2 ** 63 - 1, -(2 ** 63), float("inf"), float("-inf"),
                 float("nan")]
SCALARS = st.one_of(
    st.sampled_from(NASTY_NUMBERS),
    st.booleans(),
    st.integers(min_value=-(2 ** 63), max_value=2 ** 63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["", "box", "sphere", "mesh", "fluid", "solid", "water", "jelly",
                     "cube.obj", "open.obj", "empty.obj", "missing.obj", "/", ".", "\x00",
                     "linear", "tait", "cubic", "floor", "none", "allow", "clamp"]),
)
VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4),
    st.lists(st.floats(min_value=-1.0, max_value=1.0), min_size=3, max_size=3),
    st.dictionaries(st.text(min_size=1, max_size=6), SCALARS, max_size=2),
    st.lists(st.dictionaries(st.sampled_from(["name", "material", "shape", "x"]), SCALARS,
                             max_size=3), max_size=2),
)
KEY_NAMES = st.one_of(st.text(min_size=1, max_size=10),
                      st.sampled_from(["density", "densty", "particle_spacing", "partical_spacing",
                                       "end_time", "upper", "lower", "radius", "velocity",
                                       "youngs_modulus", "emitters", "bodies", "materials",
                                       "physics", "time_step", "kind", "hold_lower",
                                       "surface_tension", "pairs"]))


def paths(node, prefix=()):
    """Every key path of a parsed TOML document: tables, list entries and leaves."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(prefix + (k,))
            out += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            if isinstance(v, dict):
                out.append(prefix + (i,))
                out += paths(v, prefix + (i,))
    return out


def get_parent(data, path):
    node = data
    for p in path[:-1]:
        node = node[p]
    return node


def set_path(data, path, value):
    get_parent(data, path)[path[-1]] = value


def del_path(data, path):
    parent = get_parent(data, path)
    del parent[path[-1]]


def key_text(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + str(p))
    return out


def misspell(draw, name: str) -> str:
    i = draw(st.integers(0, max(len(name) - 1, 0)))
    how = draw(st.sampled_from(["drop", "swap", "insert", "case"]))
    if how == "drop" and len(name) > 1:
        return name[:i] + name[i + 1:]
    if how == "swap" and len(name) > 1 and i < len(name) - 1:
        return name[:i] + name[i + 1] + name[i] + name[i + 2:]
    if how == "case":
        return name.upper()
    return name[:i] + draw(st.sampled_from("aeiou_xz")) + name[i:]


def _numeric(v) -> bool:
    if isinstance(v, list):
        return bool(v) and all(_numeric(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


@st.composite
def cases(draw):
    """(base name, TOML text, --set overrides, what was done)."""
    base = draw(st.sampled_from(sorted(BASES)))
    data = tomllib.loads(BASES[base])
    done = []
    for _ in range(draw(st.integers(1, 3))):
        all_paths = paths(data)
        op = draw(st.sampled_from(["set", "set", "scale", "scale", "scale", "extreme",
                                   "extreme", "delete", "unknown", "misspell"]))
        if not all_paths:
            op = "unknown"
        if op == "unknown":
            tables = [()] + [p for p in all_paths if isinstance(get_parent(data, p)[p[-1]], dict)]
            where = draw(st.sampled_from(tables))
            node = data
            for p in where:
                node = node[p]
            name = draw(KEY_NAMES)
            node[name] = draw(VALUES)
            done.append(f"add {key_text(where + (name,))}")
            continue
        numeric = [p for p in all_paths if _numeric(get_parent(data, p)[p[-1]])]
        if op in ("scale", "extreme") and numeric:
            path = draw(st.sampled_from(numeric))
        else:
            path = draw(st.sampled_from(all_paths))
        if op == "set":
            set_path(data, path, draw(VALUES))
            done.append(f"set {key_text(path)}")
        elif op == "scale":
            old = get_parent(data, path)[path[-1]]
            f = draw(st.one_of(
                st.sampled_from([-1.0, 0.0, 1e-12, 1e-3, 1e3, 1e12, 1e300]),
                st.floats(min_value=0.3, max_value=3.0)))
            if isinstance(old, bool) or not isinstance(old, (int, float, list)):
                set_path(data, path, f)
            elif isinstance(old, list):
                set_path(data, path, [v * f if isinstance(v, (int, float)) else v for v in old])
            else:
                set_path(data, path, old * f)
            done.append(f"scale {key_text(path)} x {f}")
        elif op == "extreme":  # the same type and length, an extreme finite value
            old = get_parent(data, path)[path[-1]]
            ints = st.sampled_from([0, -1, 2 ** 31, 10 ** 12, 2 ** 62])
            floats = st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e-12, 1e12, -1e12, 1e200,
                                      -1e200, 1e308])
            pick = lambda v: draw(ints if isinstance(v, int) else floats)  # noqa: E731
            new = [pick(v) for v in old] if isinstance(old, list) else pick(old)
            set_path(data, path, new)
            done.append(f"extreme {key_text(path)} = {new}")
        elif op == "delete":
            del_path(data, path)
            done.append(f"delete {key_text(path)}")
        elif op == "misspell" and isinstance(path[-1], str):
            parent = get_parent(data, path)
            new = misspell(draw, path[-1])
            parent[new] = parent.pop(path[-1])
            done.append(f"rename {key_text(path)} -> {new}")
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # not every mutated tree is a TOML document
        text = BASES[base]
        done.append("(unwritable tree: base text)")
    if draw(st.integers(0, 7)) == 0:  # break the syntax
        i = draw(st.integers(0, len(text)))
        how = draw(st.sampled_from(["cut", "insert", "delete"]))
        if how == "cut":
            text = text[:i]
        elif how == "insert":
            text = text[:i] + draw(st.sampled_from(list('=[]{}"\'\n#.,\\') + ["[[", "]]"])) + text[i:]
        else:
            text = text[:i] + text[i + 1:]
        done.append(f"text {how} at {i}")
    sets = []
    for _ in range(draw(st.sampled_from([0, 0, 0, 0, 1, 1, 2]))):
        all_paths = paths(tomllib.loads(BASES[base]))
        key = draw(st.one_of(st.sampled_from([key_text(p) for p in all_paths]),
                             st.text(max_size=12)))
        raw = draw(st.one_of(st.sampled_from(["1", "-1", "0", "1e400", "nan", "[1, 2]", "[]",
                                              "\"x\"", "true", "{a = 1}", "[1,", "", "=",
                                              "bodies[9]"]),
                             st.text(max_size=8)))
        sets.append(draw(st.sampled_from([f"{key}={raw}", key, f"{key} = {raw}"])))
    return base, text, sets, done


def check_one(path, sets, tally) -> None:
    """What ``sphsolid validate`` does (load, assemble, passes, first step), in-process."""
    out = io.StringIO()
    try:
        scene = load_scene(path, sets)
        if estimate_particles(scene) > MAX_ASSEMBLED:
            tally["loaded, too large to assemble here"] += 1
            return
        with contextlib.redirect_stdout(out):
            rc = cli.cmd_validate(SimpleNamespace(scene=path, set=sets, estimate=False,
                                                  threads=None))
        assert rc == ExitCode.OK
        assert f"{path}: valid" in out.getvalue()
        tally["loaded and assembled"] += 1
    except SceneError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.strip() == msg, repr(msg)
        assert msg.startswith(f"{path}: "), msg
        if exc.key:
            assert f"{path}: {exc.key}: " in msg, msg
            assert exc.message, msg
        else:
            assert any(s in msg for s in ("not valid TOML", "no such scene file",
                                          "cannot read")), msg
        tally["refused (SceneError)"] += 1
        kind = next((k for k in ("--set", "not valid TOML", "unknown key", "expected",
                                 "must be", "missing required", "not one of", "memory",
                                 "outside the container", "overlaps", "mesh", "time step")
                     if k in msg), "other")
        tally[f"refused: {kind}"] += 1


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "cube.obj").write_text(CUBE)
    (d / "open.obj").write_text(OPEN_CUBE)
    (d / "empty.obj").write_text("")
    return d


def test_mutated_scenes_load_or_are_refused_in_one_line(folder):
    tally = Counter()

    @settings(max_examples=300, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(cases())
    def check(case):
        base, text, sets, done = case
        path = folder / f"{base}.toml"
        path.write_text(text, encoding="utf-8")
        tally["tried"] += 1
        try:
            check_one(path, sets, tally)
        except AssertionError:
            raise
        except Exception as exc:  # a traceback a user would see: report what was done
            raise AssertionError(f"{type(exc).__name__}: {exc} after {done} "
                                 f"with --set {sets}") from exc

    check()
    print(f"\nscene fuzz: {dict(tally)}")
    refused, loaded = tally["refused (SceneError)"], tally["tried"] - tally["refused (SceneError)"]
    assert tally["tried"] >= 300
    assert refused > 100 and loaded > 10  # both outcomes were exercised


CLI_CASES = [
    ("fluid", lambda t: t.replace("particle_spacing", "partical_spacing"), [],
     "simulation.partical_spacing"),
    ("solid", lambda t: t.replace("youngs_modulus = 2.0e5", 'youngs_modulus = "stiff"'), [],
     "materials[1].youngs_modulus"),
    ("mesh", lambda t: t.replace('"cube.obj"', '"open.obj"'), [], "bodies[0].file"),
    ("fluid", lambda t: t[: t.index("[[bodies]]") + 5], [], None),
    ("solid", lambda t: t, ["emitters[0].max_particles=-5"], "emitters[0].max_particles"),
    ("fluid", lambda t: t, ["simulation.time_step.max=1e400"], "simulation.time_step.max"),
]


@pytest.mark.parametrize("base, edit, sets, key", CLI_CASES,
                         ids=["misspelled", "wrong-type", "open-mesh", "broken-toml",
                              "negative-set", "infinite-set"])
def test_sphsolid_validate_refuses_in_one_line(folder, base, edit, sets, key):
    path = folder / f"cli_{base}.toml"
    path.write_text(edit(BASES[base]), encoding="utf-8")
    argv = [sys.executable, "-m", "sphsolid", "validate", str(path)]
    for s in sets:
        argv += ["--set", s]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONWARNINGS="ignore"))
    assert proc.returncode == ExitCode.SCENE, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"sphsolid: error: {path}: "), proc.stderr
    if key is not None:
        assert f": {key}: " in lines[0], lines[0]


# Inputs that lead to an overflow, a NaN, a 373 GiB allocation, an endless frame list, a
# NUL byte in a path or a division by a zero time step unless the loader checks them:
# each must load or be refused in one line.
KNOWN = [
    ("mesh", ["bodies[0].scale=1e9"]),
    ("mesh", ['bodies[0].file="a\\u0000b"']),
    ("solid", ["emitters[0].max_particles=100000000"]),
    ("fluid", ["simulation.end_time=1e12"]),
    ("fluid", ["container.upper=[1e200, 1e200, 1e200]"]),
    ("fluid", ["simulation.gravity=[1e308, 0, 0]"]),
    ("fluid", ["bodies[1].radius=1e200"]),
    ("fluid", ["bodies[0].upper=[1e200, 1e200, 1e200]"]),
    ("fluid", ["physics.pressure.speed_of_sound=1e-300"]),
    ("solid", ["materials[1].youngs_modulus=1e12", "materials[1].density=1e-300"]),
    ("fluid", ["bodies[0].velocity=[1e200, 1e200, 0]"]),
    ("solid", ["emitters[0].direction=[1e200, 1e200, 0]"]),
    ("fluid", ["simulation.time_step.max=1e300"]),
    ("drop", ["materials[0].surface_tension=100", "materials[0].density=1e-300"]),
    ("fluid", ['bodies[0].name="two\nlines"', "bodies[1].name=\"two\nlines\""]),
    ("fluid", ["a\nb=1"]),
]


@pytest.mark.parametrize("base, sets", KNOWN, ids=[f"{b}:{';'.join(s)}" for b, s in KNOWN])
def test_extreme_inputs_load_or_are_refused_in_one_line(folder, base, sets):
    path = folder / f"known_{base}.toml"
    path.write_text(BASES[base], encoding="utf-8")
    check_one(path, sets, Counter())
