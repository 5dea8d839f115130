"""POV-Ray pictures of meshed frames: ``OUT/render/frame_NNNNN.pov`` and ``.png``.

Each frame's scene (POV-Ray 3.7 SDL) includes that frame's ``OUT/meshes/*.inc`` and holds:

* a camera framing the container box ``[lower, upper]`` (looking from the front, -y,
  30 degrees round to the right and 25 degrees above, 40 degrees wide, far enough that all
  eight corners are in the picture; for a floor or no container, whose box only bounds
  the domain, the box framed is what it holds at the start, see :func:`view_box`), a key
  light above the camera's left and a shadowless fill light at the camera;
* a water-like material for each fluid (clear with a blue tint that deepens with depth,
  index of refraction 1.33, Fresnel reflection) and an opaque coloured material per solid
  (yellow first: the duck);
* a checkered floor at the container's lower face and, for ``container.type = "box"``,
  the glass box: walls and bottom d/2 thick outside the container (thinner than the wall
  particles' layers: slabs 2 d thick go dark edge-on, from internal reflection), index of
  refraction 1.5, open at the top so the camera sees the water without a lid's
  reflections.

Axes: the simulation is right-handed with z up (SI, metres); POV-Ray is left-handed with y
up, so every point ``(x, y, z)`` is written ``<x, z, y>`` (see :mod:`.writers`).

POV-Ray runs in ``OUT`` (its ``#include`` paths resolve against the working directory),
headless (``-D``), writing to a temporary name that is renamed when it succeeds.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..errors import ToolError
from ..io import layout
from ..io.files import atomic_write_json, atomic_write_text

#: POV-Ray's binary and the Debian package that provides it
POVRAY = "povray"
POVRAY_PACKAGE = "povray"
FFMPEG = "ffmpeg"
FFMPEG_PACKAGE = "ffmpeg"

FLUID_TINTS = [(0.80, 0.92, 1.00), (0.95, 0.85, 0.70), (0.85, 1.00, 0.85), (1.0, 0.85, 0.9)]
SOLID_COLOURS = [(1.00, 0.78, 0.05), (0.85, 0.20, 0.15), (0.20, 0.60, 0.25),
                 (0.25, 0.40, 0.85), (0.70, 0.35, 0.75), (0.95, 0.55, 0.15)]


def missing_tool_message(binary: str, package: str) -> str:
    label = {"povray": "POV-Ray", "ffmpeg": "ffmpeg"}.get(binary, binary)
    return (f"{label} is not installed (no `{binary}` on PATH); install the Debian "
            f"package `{package}`: apt-get install -y {package}")


def _pov(p) -> str:
    x, y, z = (float(c) for c in p)
    return f"<{x:.6g}, {z:.6g}, {y:.6g}>"  # (x, y, z) -> POV-Ray <x, z, y>


def _nice(x: float) -> float:
    """The number 1, 2 or 5 times a power of ten nearest x (x > 0), for the floor's tiles."""
    e = 10.0 ** math.floor(math.log10(x))
    return min((m * e for m in (1, 2, 5, 10)), key=lambda v: abs(math.log(v / x)))


def camera(lower, upper, width: int, height: int, azimuth: float = 30.0,
           elevation: float = 25.0, angle: float = 40.0):
    """(eye, look_at) in simulation coordinates that frame the box [lower, upper]."""
    lo = np.asarray(lower, float)
    hi = np.asarray(upper, float)
    c = 0.5 * (lo + hi)
    az, el = math.radians(azimuth), math.radians(elevation)
    back = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    fwd = -back
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    tx = math.tan(math.radians(angle) / 2)
    ty = tx * height / width
    dist = 0.0
    for corner in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3):
        p = corner - c
        depth = p @ fwd
        dist = max(dist, abs(p @ right) / tx - depth, abs(p @ up) / ty - depth)
    return c + 1.08 * dist * back, c


def view_box(run):
    """The box the camera frames: the container for a glass box; otherwise (a floor, or no
    container, whose box only bounds the domain) what is in it at the start, the frame-0
    particles and the emitter nozzles, widened to at least half its height on each side
    of its centre and clipped to the container, so a splash still fits."""
    con = run.scene.container
    lo = np.asarray(con.lower, float)
    hi = np.asarray(con.upper, float)
    if con.type == "box" or 0 not in run.frames:
        return lo, hi
    pts = [run.read_frame(0)["x"]]
    for e in run.scene.emitters:
        pts.append(np.asarray(e.center, float) + e.radius * np.vstack([np.eye(3), -np.eye(3)]))
    pts = np.vstack(pts)
    a = np.maximum(pts.min(axis=0) - 2 * run.d, lo)
    b = np.minimum(pts.max(axis=0) + 2 * run.d, hi)
    a[2] = lo[2]
    half = max(0.5 * (b[2] - a[2]), 0.5 * float(np.max(b[:2] - a[:2])))
    c = 0.5 * (a + b)
    a[:2] = np.maximum(np.minimum(a[:2], c[:2] - half), lo[:2])
    b[:2] = np.minimum(np.maximum(b[:2], c[:2] + half), hi[:2])
    return a, b


def pov_scene(run, k: int, record: dict, width: int, height: int) -> str:
    """The POV-Ray scene of frame k with the meshes listed in its mesh record."""
    con = run.scene.container
    lo = np.asarray(con.lower, float)
    hi = np.asarray(con.upper, float)
    view_lo, view_hi = view_box(run)
    size = float(np.max(view_hi - view_lo))
    cam = run.scene.render
    eye, at = camera(view_lo, view_hi, width, height, cam.azimuth, cam.elevation, cam.angle)
    if cam.look_at is not None:
        at = np.asarray(cam.look_at, float)
    if cam.eye is not None:
        eye = np.asarray(cam.eye, float)
    t = 0.5 * run.d  # glass thickness (see the module docstring)
    floor_z = lo[2] - (t if con.type == "box" else 0.0)
    tile = _nice(size / 8)
    key = at + size * np.array([-1.2, -1.6, 2.6])
    lines = [
        f"// sphsolid frame {k}: {run.out.name}; units m; POV-Ray axes <x, z, y>",
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 max_trace_level 10 adc_bailout 0.02 }",
        f"camera {{ perspective location {_pov(eye)} look_at {_pov(at)} sky <0, 1, 0>",
        f"         right x * {width / height:.6g} up y angle {cam.angle:g} }}",
        f"light_source {{ {_pov(key)} color rgb <1.0, 0.97, 0.92> }}",
        f"light_source {{ {_pov(eye)} color rgb 0.35 shadowless }}",
        "sky_sphere { pigment { gradient y color_map { [0.0 color rgb <0.93, 0.95, 0.98>]",
        "                                                [1.0 color rgb <0.50, 0.65, 0.85>] } } }",
        f"plane {{ y, {floor_z:.6g}",
        f"  texture {{ pigment {{ checker color rgb 0.82 color rgb 0.58 scale {tile:.6g} }}",
        "            finish { diffuse 0.8 specular 0.05 } } }",
    ]
    if con.type == "box":
        # Five plain boxes, not a CSG difference: a ray tests each slab directly. The glass
        # casts no shadow (it would only dim the floor, and every shadow ray through it is
        # a further refraction chain).
        glass = ("material { texture { pigment { rgbf <0.97, 0.99, 1.0, 0.96> }\n"
                 "    finish { ambient 0 diffuse 0.02 specular 0.5 roughness 0.005\n"
                 "             reflection { 0.03, 0.5 fresnel on } conserve_energy } }\n"
                 "  interior { ior 1.5 } } no_shadow")
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        slabs = [((x0 - t, y0 - t, z0 - t), (x1 + t, y1 + t, z0)),   # bottom
                 ((x0 - t, y0 - t, z0), (x0, y1 + t, z1)),           # x walls
                 ((x1, y0 - t, z0), (x1 + t, y1 + t, z1)),
                 ((x0, y0 - t, z0), (x1, y0, z1)),                   # y walls
                 ((x0, y1, z0), (x1, y1 + t, z1))]
        lines += [f"box {{ {_pov(a)} {_pov(b)}\n  {glass} }}" for a, b in slabs]
    fluids = solids = 0
    colours = material_colours(run.scene)
    for m in record.get("meshes", ()):
        inc = layout.MESH.format(name=m["name"], k=k, ext="inc")
        lines.append(f'#include "{layout.MESHES}/{inc}"')
        if m["kind"] == "fluid":
            r, g, b = colours.get(m.get("material"), FLUID_TINTS[fluids % len(FLUID_TINTS)])
            fluids += 1
            lines += [
                f"object {{ {m['pov']}",
                f"  material {{ texture {{ pigment {{ rgbf <{r}, {g}, {b}, 0.94> }}",
                "                       finish { ambient 0 diffuse 0.04 specular 0.8 "
                "roughness 0.002",
                "                                reflection { 0.02, 0.9 fresnel on } "
                "conserve_energy } }",
                f"             interior {{ ior 1.33 fade_distance {0.5 * size:.4g} fade_power 1001",
                f"                        fade_color <{0.55 * r:.3g}, {0.85 * g:.3g}, "
                f"{0.95 * b:.3g}> }} }}",
                "}",
            ]
        else:
            r, g, b = colours.get(m.get("material"),
                                  SOLID_COLOURS[solids % len(SOLID_COLOURS)])
            solids += 1
            lines += [
                f"object {{ {m['pov']}",
                f"  texture {{ pigment {{ color rgb <{r}, {g}, {b}> }}",
                "            finish { ambient 0.08 diffuse 0.75 specular 0.35 roughness 0.02 } }",
                "}",
            ]
    return "\n".join(lines) + "\n"


def _render_record(run, k: int, width: int, height: int, antialias: float):
    """What frame k's picture is made from: the picture settings and the frame's mesh
    record (its mesh settings and the particle file's stamp); None if it has no current
    meshes."""
    from .meshing import frame_is_meshed, frame_record

    if not frame_is_meshed(run, k, None):
        return None
    record = {"frame": k, "width": int(width), "height": int(height),
              "antialias": float(antialias), "meshes": frame_record(run, k)}
    colours = material_colours(run.scene)
    if colours:  # a colour set in the scene is part of what the picture is made from
        record["colors"] = colours
    from ..scene import scene_to_dict

    camera_keys = scene_to_dict(run.scene).get("render", {})
    if camera_keys != scene_to_dict(type(run.scene)()).get("render", {}):
        record["camera"] = camera_keys  # so is a camera the scene sets
    return record


def material_colours(scene) -> dict:
    """``{material name: [r, g, b]}`` of the materials whose ``color`` the scene sets."""
    return {m.name: [float(c) for c in m.color] for m in scene.materials
            if m.color is not None}


def render_is_current(run, k: int, width: int = 640, height: int = 480,
                      antialias: float = 0.3) -> bool:
    """Frame k's picture exists and was made at these picture settings from the frame's
    current meshes (``render/frame_NNNNN.json`` holds what it was made from), so that a
    run written again with ``--overwrite``, or a new ``--width``/``--antialias``, makes
    it again."""
    png = layout.render_path(run.out, k)
    want = _render_record(run, k, width, height, antialias)
    if want is None or not png.is_file():
        return False
    try:
        with open(layout.render_path(run.out, k, "json"), encoding="utf-8") as fh:
            have = json.load(fh)
    except (OSError, ValueError):
        return False
    return have == want


def render_frame(out, k: int, width: int = 640, height: int = 480, antialias: float = 0.3,
                 threads: int = 1, force: bool = False) -> dict:
    """Render frame k (meshing it first with the default settings if it has no current
    meshes)."""
    from .meshing import Settings, frame_record, mesh_frame, open_run

    run = open_run(out)
    png = layout.render_path(run.out, k)
    mesh_frame(run.out, k, Settings(), any_settings=True)
    record = frame_record(run, k)
    if not force and render_is_current(run, k, width, height, antialias):
        return {"frame": k, "skipped": True}
    made_from = _render_record(run, k, width, height, antialias)
    stamp = layout.render_path(run.out, k, "json")
    stamp.unlink(missing_ok=True)  # a picture without its record is never current
    pov = layout.render_path(run.out, k, "pov")
    atomic_write_text(pov, pov_scene(run, k, record, width, height))
    binary = shutil.which(POVRAY)
    if binary is None:
        raise ToolError(missing_tool_message(POVRAY, POVRAY_PACKAGE))
    tmp = layout.part_path(png)
    cmd = [binary, f"+I{pov.relative_to(run.out)}", f"+O{tmp.relative_to(run.out)}", "+FN",
           f"+W{width}", f"+H{height}", "-D", "-P", f"+WT{max(1, threads)}", f"+L{run.out}"]
    cmd.append(f"+A{antialias:g}" if antialias > 0 else "-A")
    try:
        proc = subprocess.run(cmd, cwd=run.out, capture_output=True, text=True)
        if proc.returncode != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            tail = " | ".join(proc.stderr.strip().splitlines()[-4:])
            raise ToolError(f"POV-Ray failed on {pov} (exit {proc.returncode}): {tail}")
        os.replace(tmp, png)
    finally:
        tmp.unlink(missing_ok=True)
        # POV-Ray's state file for continuing a trace (20 MB at 1600 x 1200), left when
        # the render is stopped
        tmp.with_suffix(".pov-state").unlink(missing_ok=True)
    atomic_write_json(stamp, made_from)
    return {"frame": k, "skipped": False}


def join_video(out, frames: list[int], fps: float) -> Path:
    """``OUT/render/video.mp4`` from the PNGs of ``frames`` (consecutive) with ffmpeg."""
    binary = shutil.which(FFMPEG)
    if binary is None:
        raise ToolError(missing_tool_message(FFMPEG, FFMPEG_PACKAGE))
    rdir = Path(out) / layout.RENDER
    dst = rdir / layout.VIDEO
    tmp = layout.part_path(dst)
    cmd = [binary, "-y", "-loglevel", "error", "-framerate", f"{fps:g}",
           "-start_number", str(frames[0]), "-i", str(rdir / layout.RENDER_FRAMES),
           "-frames:v", str(len(frames)), "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
           "-c:v", "libx264", "-pix_fmt", "yuv420p", str(tmp)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or not tmp.is_file():
            tail = " | ".join(proc.stderr.strip().splitlines()[-3:])
            raise ToolError(f"ffmpeg failed (exit {proc.returncode}): {tail}")
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    return dst


def join_gif(out, frames: list[int], fps: float, width: int | None = None) -> Path:
    """``OUT/render/video.gif`` from the PNGs of ``frames`` with Pillow (no ffmpeg needed),
    scaled to ``width`` pixels if given; it loops."""
    from PIL import Image

    rdir = Path(out) / layout.RENDER
    dst = rdir / layout.GIF
    pictures = []
    for k in frames:
        pic = Image.open(rdir / (layout.RENDER_FRAMES % k)).convert("RGB")
        if width and pic.width != width:
            pic = pic.resize((width, max(1, round(pic.height * width / pic.width))),
                             Image.LANCZOS)
        pictures.append(pic.quantize(colors=256, method=Image.Quantize.MEDIANCUT))
    tmp = layout.part_path(dst)
    try:
        pictures[0].save(tmp, format="GIF", save_all=True, append_images=pictures[1:],
                         duration=max(20, round(1000.0 / fps)), loop=0, optimize=True)
        os.replace(tmp, dst)
    finally:
        tmp.unlink(missing_ok=True)
    return dst
