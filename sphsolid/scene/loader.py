"""TOML scene -> frozen dataclasses, with errors that name the file, the key and a fix.

Every error is a :class:`SceneError` whose text is one line:
``<file>: <key.path>: <what is wrong>[ (did you mean '<key>'?)]``.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
import typing
from pathlib import Path

from ..errors import InputError
from . import schema
from .schema import SHAPE_KEYS, Scene


def _one_line(text: str) -> str:
    """``text`` with control characters (a newline in a quoted key or --set) escaped."""
    return text if text.isprintable() else "".join(
        c if c.isprintable() else repr(c)[1:-1] for c in text)


class SceneError(InputError):
    """A scene that cannot be run; the message is one line for the user."""

    def __init__(self, file, key: str, message: str):
        self.file = _one_line(str(file))
        self.key = _one_line(key)
        self.message = _one_line(message)
        file, key, message = self.file, self.key, self.message
        where = f"{self.file}: {key}: " if key else f"{self.file}: "
        super().__init__(where + message)


MAX_FRAMES = 1_000_000  # frames a run may write (each one a file)


# --------------------------------------------------------------------------- overrides
_IDX = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")


def _split_key(path: str) -> list:
    parts: list = []
    for tok in path.split("."):
        m = _IDX.match(tok)
        if m:
            parts += [m.group(1), int(m.group(2))]
        elif tok.isdigit():
            parts.append(int(tok))
        elif tok:
            parts.append(tok)
        else:
            raise ValueError(f"empty component in key {path!r}")
    return parts


def parse_override(text: str):
    """``a.b[0].c=value`` -> (['a', 'b', 0, 'c'], value); value parsed as TOML, else a string."""
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, raw = text.split("=", 1)
    key = key.strip()
    try:
        doc = tomllib.loads(f"v = {raw.strip()}")
    except tomllib.TOMLDecodeError:
        doc = {"v": raw.strip()}
    if set(doc) != {"v"}:  # '1\n[x]' (a pasted newline) parses as the value 1 and a table
        raise ValueError(f"the value {raw.strip()!r} is more than one TOML value")
    return _split_key(key), doc["v"]


def _kind(node) -> str:
    return ("a table" if isinstance(node, dict) else "a list" if isinstance(node, list)
            else f"the value {node!r}")


def apply_override(data: dict, parts: list, value) -> None:
    """Set ``data[parts...] = value``, making missing tables. A path through a value that
    is not a table or a list is a ValueError that says what is there, not Python's
    "'float' object does not support item assignment"."""
    node = data
    for depth, k in enumerate(parts):
        here = _fmt_path(parts[:depth]) or "the scene"
        if isinstance(k, int):
            if not isinstance(node, list):
                raise ValueError(f"{here} is {_kind(node)}, not a list: it has no [{k}]")
            if k >= len(node):
                raise ValueError(f"index {k} is out of range ({here} has {len(node)} entries)")
        elif not isinstance(node, dict):
            raise ValueError(f"{here} is {_kind(node)}, not a table: it has no key {k!r}"
                             + (f" (write {here}[N].{k})" if isinstance(node, list) else ""))
        if depth == len(parts) - 1:
            node[k] = value
            return
        if not isinstance(k, int) and k not in node:
            node[k] = [] if isinstance(parts[depth + 1], int) else {}
        node = node[k]


# --------------------------------------------------------------------------- conversion
def _fmt_path(path: list) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (("." if out else "") + p)
    return out


def _unwrap_optional(tp):
    if typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0], True
    return tp, False


def _type_name(tp) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is str:
        return "a string"
    if tp is bool:
        return "true or false"
    if typing.get_origin(tp) is tuple:
        return "a list"
    if dataclasses.is_dataclass(tp):
        return "a table"
    return str(tp)


def _convert(tp, value, path, file):
    key = _fmt_path(path)
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(file, key, f"expected true or false, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(file, key, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise SceneError(file, key, f"expected a finite number, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(file, key, f"expected an integer, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise SceneError(file, key, f"expected a string, got {value!r}")
        return value
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list):
            raise SceneError(file, key, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, path + [i], file) for i, v in enumerate(value))
        if len(value) != len(args):
            raise SceneError(file, key, f"expected a list of {len(args)} numbers, got {value!r}")
        return tuple(_convert(a, v, path + [i], file) for i, (a, v) in enumerate(zip(args, value)))
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, path, file)
    raise TypeError(f"unsupported schema type {tp}")  # a bug in schema.py, not user input


def _check_bounds(f: dataclasses.Field, value, key, file):
    meta = f.metadata
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    choices = meta.get("choices")
    if choices and value not in choices:
        close = difflib.get_close_matches(str(value), [str(c) for c in choices], n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise SceneError(file, key, f"{value!r} is not one of {', '.join(map(repr, choices))}{hint}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and isinstance(value, (int, float)):
        if value < lo or (meta.get("lo_open") and value == lo):
            op = ">" if meta.get("lo_open") else ">="
            raise SceneError(file, key, f"must be {op} {lo}{unit}, got {value}")
    if hi is not None and isinstance(value, (int, float)) and value > hi:
        raise SceneError(file, key, f"must be <= {hi}{unit}, got {value}")


def from_dict(cls, data, path: list, file):
    """Build dataclass ``cls`` from a TOML table, rejecting unknown keys and bad values."""
    key = _fmt_path(path)
    if not isinstance(data, dict):
        raise SceneError(file, key or "(top level)", f"expected a table, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for k in data:
        if k not in fields:
            close = difflib.get_close_matches(k, list(fields), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SceneError(file, _fmt_path(path + [k]), f"unknown key{hint}")
    kwargs = {}
    for name, f in fields.items():
        sub = path + [name]
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise SceneError(file, _fmt_path(sub), "missing required key")
            continue
        tp, optional = _unwrap_optional(hints[name])
        value = _convert(tp, data[name], sub, file)
        _check_bounds(f, value, _fmt_path(sub), file)
        kwargs[name] = value
    return cls(**kwargs)


# --------------------------------------------------------------------------- cross-checks
def _cross_check(scene: Scene, file, base_dir: Path) -> Scene:
    names = [m.name for m in scene.materials]
    for i, m in enumerate(scene.materials):
        if names.index(m.name) != i:
            raise SceneError(file, f"materials[{i}].name", f"duplicate material {m.name!r}")
        if m.color is not None and not all(0.0 <= c <= 1.0 for c in m.color):
            raise SceneError(file, f"materials[{i}].color",
                             f"each of r, g, b must be between 0 and 1, got {list(m.color)}")
    if not scene.bodies:
        raise SceneError(file, "bodies", "the scene has no [[bodies]]")
    cam = scene.render
    if cam.eye is not None and cam.look_at is not None:
        view = [a - b for a, b in zip(cam.look_at, cam.eye)]
        if math.hypot(view[0], view[1]) <= 1e-9 * max(1.0, abs(view[2])):
            # POV-Ray's sky is +z: a camera looking straight up or down has no "up"
            raise SceneError(file, "render.look_at", "must not be straight above, below or "
                                                     "at render.eye")
    body_names = [b.name for b in scene.bodies]
    c = scene.container
    if any(u <= l for l, u in zip(c.lower, c.upper)):
        raise SceneError(file, "container.upper", "must exceed container.lower in x, y and z")
    d = scene.simulation.particle_spacing
    if min(u - l for l, u in zip(c.lower, c.upper)) < 2 * d:
        raise SceneError(file, "container", f"the container is thinner than two particle "
                                            f"spacings ({2 * d} m)")
    _check_periodic(file, scene)
    if scene.physics.transport_velocity is not None and scene.physics.particle_shifting is not None:
        # both move the particles away from crowded places, each by its own law
        raise SceneError(file, "physics.transport_velocity",
                         "the transport velocity and [physics.particle_shifting] both keep "
                         "the particles ordered: use one of them")
    _check_dfsph(file, scene)
    if scene.physics.delta_sph is not None:
        if scene.physics.pressure is None:
            raise SceneError(file, "physics.delta_sph", "the continuity density feeds the "
                                                        "pressure: add [physics.pressure]")
        for other in ("transport_velocity", "particle_shifting"):
            if getattr(scene.physics, other) is not None:
                # both move particles by more than dt v, which the continuity equation
                # does not see: the density would drift from the arrangement
                raise SceneError(file, "physics.delta_sph",
                                 f"the continuity density does not follow the extra move "
                                 f"of [physics.{other}]: use one of them")
    bodies = []
    for i, b in enumerate(scene.bodies):
        here = f"bodies[{i}]"
        if body_names.index(b.name) != i:
            raise SceneError(file, f"{here}.name", f"duplicate body {b.name!r}")
        if b.material not in names:
            close = difflib.get_close_matches(b.material, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SceneError(file, f"{here}.material", f"unknown material {b.material!r}{hint}")
        defaults = {f.name: f.default for f in dataclasses.fields(schema.Body)}
        for shape, keys in SHAPE_KEYS.items():
            if shape == b.shape:
                continue
            for k in keys - SHAPE_KEYS[b.shape]:
                if getattr(b, k) != defaults[k]:
                    raise SceneError(file, f"{here}.{k}", f"not used by shape {b.shape!r}")
        if b.shape == "box":
            for k in ("lower", "upper"):
                if getattr(b, k) is None:
                    raise SceneError(file, f"{here}.{k}", "missing required key for a box")
            if any(u <= l for l, u in zip(b.lower, b.upper)):
                raise SceneError(file, f"{here}.upper", "must exceed lower in x, y and z")
        elif b.shape == "sphere":
            for k in ("center", "radius"):
                if getattr(b, k) is None:
                    raise SceneError(file, f"{here}.{k}", "missing required key for a sphere")
        elif b.shape == "ellipsoid":
            for k in ("center", "semi_axes"):
                if getattr(b, k) is None:
                    raise SceneError(file, f"{here}.{k}", "missing required key for an ellipsoid")
            if min(b.semi_axes) <= 0.0:
                raise SceneError(file, f"{here}.semi_axes", "every semi-axis must be > 0 m")
        elif b.shape == "mesh":
            if b.file is None:
                raise SceneError(file, f"{here}.file", "missing required key for a mesh")
            if "\x00" in b.file:
                raise SceneError(file, f"{here}.file", f"{b.file!r} is not a file name")
            p = Path(b.file)
            if not p.is_absolute():
                p = (base_dir / p).resolve()
            b = dataclasses.replace(b, file=str(p))
        bodies.append(b)
    for i, m in enumerate(scene.materials):
        if m.kind == "solid" and m.youngs_modulus is None:
            raise SceneError(file, f"materials[{i}].youngs_modulus",
                             "a solid material needs youngs_modulus [Pa]")
        if m.kind == "fluid" and m.youngs_modulus is not None:
            raise SceneError(file, f"materials[{i}].youngs_modulus",
                             "only solid materials have a Young's modulus")
    if not scene.output.dir.strip() or "\x00" in scene.output.dir:
        raise SceneError(file, "output.dir", f"{scene.output.dir!r} does not name a folder")
    taken = {b.name for b in bodies}
    for i, e in enumerate(scene.emitters):  # names appear in run.json and the reports
        if e.name in taken:
            raise SceneError(file, f"emitters[{i}].name",
                             f"the name {e.name!r} is already a body's or an emitter's")
        taken.add(e.name)
    kinds = {m.name: m.kind for m in scene.materials}
    for i, b in enumerate(bodies):
        held = (b.hold_lower is not None, b.hold_upper is not None)
        if any(held) and not all(held):
            raise SceneError(file, f"bodies[{i}].hold_upper" if held[0] else
                             f"bodies[{i}].hold_lower", "give both hold_lower and hold_upper")
        if all(held) and any(u <= lo for lo, u in zip(b.hold_lower, b.hold_upper)):
            raise SceneError(file, f"bodies[{i}].hold_upper", "must exceed hold_lower in x, y "
                                                               "and z")
        if any(held) and kinds[b.material] != "solid":
            raise SceneError(file, f"bodies[{i}].hold_lower", "only solid bodies can be held")
        if kinds[b.material] == "solid" and scene.physics.elasticity is None:
            raise SceneError(file, f"bodies[{i}].material",
                             f"body {b.name!r} is solid but the scene has no "
                             f"[physics.elasticity] table")
    for i, e in enumerate(scene.emitters):
        here = f"emitters[{i}]"
        if e.material not in names:
            close = difflib.get_close_matches(e.material, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SceneError(file, f"{here}.material", f"unknown material {e.material!r}{hint}")
        if kinds[e.material] != "fluid":
            raise SceneError(file, f"{here}.material", "an emitter emits a fluid material")
        if math.sqrt(sum(v * v for v in e.direction)) == 0.0:
            raise SceneError(file, f"{here}.direction", "must not be the zero vector")
        if any(not (lo <= x <= hi) for x, lo, hi in zip(e.center, c.lower, c.upper)):
            raise SceneError(file, f"{here}.center", "the nozzle must be inside the container")
        if e.stop <= e.start:
            raise SceneError(file, f"{here}.stop", "must be after start")
        if e.radius < 0.5 * d:
            raise SceneError(file, f"{here}.radius",
                             f"smaller than half a particle spacing ({0.5 * d} m)")
    if scene.physics.pressure is None:
        # without a pressure force nothing keeps a fluid's particles apart: it falls
        # through itself onto the floor, a run that ends with exit 0 and means nothing
        fluid = {m.name for m in scene.materials if m.kind == "fluid"}
        users = [f"bodies[{i}]" for i, b in enumerate(scene.bodies) if b.material in fluid]
        users += [f"emitters[{i}]" for i, e in enumerate(scene.emitters)
                  if e.material in fluid]
        if users:
            raise SceneError(file, "physics.pressure",
                             f"the scene has fluid ({', '.join(users[:3])}"
                             f"{' ...' if len(users) > 3 else ''}) but no [physics.pressure] "
                             f"table: without a pressure force the fluid falls through "
                             f"itself; add [physics.pressure]")
    if scene.physics.artificial_viscosity is not None and scene.physics.pressure is None:
        raise SceneError(file, "physics.artificial_viscosity",
                         "needs the speed of sound of a [physics.pressure] table")
    pr = scene.physics.pressure
    if pr is not None and pr.stiffness is not None and pr.speed_of_sound is not None:
        raise SceneError(file, "physics.pressure.stiffness",
                         "give either stiffness or speed_of_sound, not both")
    if pr is not None and pr.stiffness is not None and pr.eos != "linear":
        raise SceneError(file, "physics.pressure.stiffness",
                         "stiffness is the linear EOS's k; for tait give speed_of_sound")
    st = scene.physics.surface_tension
    sigma_any = [i for i, m in enumerate(scene.materials) if m.surface_tension > 0.0]
    if st is None and sigma_any:
        raise SceneError(file, f"materials[{sigma_any[0]}].surface_tension",
                         "a surface-tension coefficient needs a [physics.surface_tension] table")
    if st is not None:
        seen = set()
        for i, p in enumerate(st.pairs):
            here = f"physics.surface_tension.pairs[{i}]"
            if st.model == "mueller2003":
                raise SceneError(file, here, "mueller2003 is a single-phase model: pair "
                                             "coefficients need model = 'paper_eq10'")
            for k, name in enumerate(p.materials):
                if name not in names:
                    close = difflib.get_close_matches(name, names, n=1)
                    hint = f" (did you mean {close[0]!r}?)" if close else ""
                    raise SceneError(file, f"{here}.materials[{k}]",
                                     f"unknown material {name!r}{hint}")
            if p.materials[0] == p.materials[1]:
                raise SceneError(file, f"{here}.materials",
                                 "a pair needs two different materials")
            key = frozenset(p.materials)
            if key in seen:
                raise SceneError(file, f"{here}.materials", "this pair is listed twice")
            seen.add(key)
        if not sigma_any and not any(p.coefficient > 0.0 for p in st.pairs):
            raise SceneError(file, "physics.surface_tension",
                             "every coefficient is 0: set a material's surface_tension "
                             "[N/m] (or a pair's), or remove the table")
        if scene.physics.pressure is None:
            raise SceneError(file, "physics.surface_tension",
                             "needs a [physics.pressure] table (curvature forces on "
                             "particles without pressure have nothing to balance them)")
    frames = scene.simulation.end_time * scene.simulation.fps
    if frames > MAX_FRAMES:
        raise SceneError(file, "simulation.end_time",
                         f"end_time x fps = {frames:.3g} frames; at most {MAX_FRAMES:,}")
    ts = scene.simulation.time_step
    if ts.min >= ts.max:
        raise SceneError(file, "simulation.time_step.min", "must be below time_step.max")
    return dataclasses.replace(scene, bodies=tuple(bodies))


def _check_dfsph(file, scene) -> None:
    """DFSPH solves for the pressure: the WCSPH keys that shape the equation of state, and
    the effects that need a pressure of their own, cannot go with it (exit 3)."""
    pr = scene.physics.pressure
    if pr is None or pr.model != "dfsph":
        return
    wcsph_only = {"eos": "the equation of state is WCSPH's",
                  "multiphase": "the stiffness of each material is WCSPH's",
                  "interface": "the pair pressure between two fluids is WCSPH's Eq. (6) form",
                  "negative_pressure": "DFSPH's pressure is never negative"}
    defaults = schema.Pressure()
    for key, why in wcsph_only.items():
        if getattr(pr, key) != getattr(defaults, key):
            raise SceneError(file, f"physics.pressure.{key}",
                             f"{why}; model = \"dfsph\" solves for the pressure: remove the "
                             f"key or use model = \"wcsph\"")
    for other, why in (("delta_sph", "the density is summed each step for the solve"),
                       ("transport_velocity", "it needs a background pressure of its own")):
        if getattr(scene.physics, other) is not None:
            raise SceneError(file, f"physics.{other}",
                             f"[physics.{other}] does not work with physics.pressure.model = "
                             f"\"dfsph\": {why}")


def _check_periodic(file, scene) -> None:
    """A periodic axis must be one along which nothing else bounds the domain, and its
    length must continue the particle lattice through the faces (neighbors/periodic.py)."""
    c = scene.container
    key = "container.periodic"
    for a in c.periodic:
        if a not in ("x", "y", "z"):
            close = difflib.get_close_matches(a, ["x", "y", "z"], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SceneError(file, key, f"{a!r} is not an axis: use \"x\", \"y\" or \"z\"{hint}")
    if len(set(c.periodic)) != len(c.periodic):
        raise SceneError(file, key, f"an axis is listed twice in {list(c.periodic)}")
    if not c.periodic:
        return
    if c.type == "box":
        raise SceneError(file, key, "a box has walls on every face, so no axis of it can "
                                    "wrap around: use container.type = \"floor\" (a floor "
                                    "under x and y) or \"none\"")
    if c.type == "floor" and "z" in c.periodic:
        raise SceneError(file, key, "z is the floor's axis: a floor container can wrap "
                                    "around on x and y only")
    if scene.emitters:
        raise SceneError(file, key, "a periodic domain cannot have emitters (emitters[0]): "
                                    "they would fill it without end")
    if scene.physics.surface_tension is not None:
        raise SceneError(file, key, "surface tension does not work in a periodic domain "
                                    "yet: remove [physics.surface_tension] or the periodic "
                                    "axes")
    d = scene.simulation.particle_spacing
    H = scene.simulation.support_ratio * d
    g = scene.simulation.gravity
    for a in c.periodic:
        k = "xyz".index(a)
        L = c.upper[k] - c.lower[k]
        cells = L / d
        if abs(cells - round(cells)) > 1e-6 * max(1.0, cells):
            raise SceneError(file, "container.upper",
                             f"the container's length along periodic axis {a}, {L:.6g} m, "
                             f"is not a whole number of particle spacings ({cells:.6g} d): "
                             f"the lattice would not continue through its faces")
        if L <= 2.0 * H:
            raise SceneError(file, "container.upper",
                             f"the container's length along periodic axis {a}, {L:.6g} m, "
                             f"must exceed twice the support radius H = {H:.6g} m")
        if g[k] != 0.0 and c.type == "none":
            raise SceneError(file, "simulation.gravity",
                             f"gravity along periodic axis {a} of a container without "
                             f"walls accelerates everything in it without end")


def load_scene(path, overrides: list[str] | tuple = ()) -> Scene:
    """Read, override, convert and check a scene file; raise :class:`SceneError` on any fault."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(path, "", "no such scene file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(path, "", f"cannot read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(path, "", f"not valid TOML: {exc}") from None
    given = {}  # key path -> the --set that gave it
    for ov in overrides:
        try:
            parts, value = parse_override(ov)
            apply_override(data, parts, value)
        except (ValueError, TypeError, KeyError) as exc:
            raise SceneError(path, f"--set {ov}", str(exc)) from None
        given[_fmt_path(parts)] = ov
    try:
        scene = from_dict(Scene, data, [], path)
        return _cross_check(scene, path, path.parent)
    except SceneError as exc:
        # a fault in a value the command line gave names the --set that gave it: for --set
        # simulation.endtime=1, 'scene.toml: simulation.endtime: unknown key' alone would
        # send the user to look for the key in the file
        for key, ov in given.items():
            if exc.key == key or exc.key.startswith((key + ".", key + "[")) \
                    or key.startswith((exc.key + ".", exc.key + "[")):
                raise SceneError(exc.file, exc.key,
                                 f"{exc.message} (given by --set {ov})") from None
        raise


# --------------------------------------------------------------------------- writing
def scene_to_dict(scene: Scene) -> dict:
    """The fully resolved scene as plain TOML-able data (None values dropped)."""

    def clean(obj):
        if dataclasses.is_dataclass(obj):
            return {f.name: clean(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                    if getattr(obj, f.name) is not None}
        if isinstance(obj, tuple):
            return [clean(v) for v in obj]
        return obj

    return clean(scene)


def dump_scene(scene: Scene) -> str:
    import tomli_w

    return tomli_w.dumps(scene_to_dict(scene))


def iter_keys(cls=Scene, prefix: str = ""):
    """(key path, type, default, unit, bounds, doc) for every parameter, for ``sphsolid keys``."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp, _ = _unwrap_optional(hints[f.name])
        key = f"{prefix}{f.name}"
        origin_args = typing.get_args(tp)
        if dataclasses.is_dataclass(tp):
            yield from iter_keys(tp, key + ".")
            continue
        if typing.get_origin(tp) is tuple and origin_args and dataclasses.is_dataclass(origin_args[0]):
            yield from iter_keys(origin_args[0], f"{key}[].")
            continue
        default = f.default if f.default is not dataclasses.MISSING else "(required)"
        yield key, _type_name(tp), default, f.metadata.get("unit", ""), f.metadata, f.metadata.get("doc", "")
