"""``sphsolid render``: the POV-Ray scene, a tiny render, and the missing-tool exit code.

The render test needs the ``povray`` binary (Debian package ``povray``; ``.ci/run``
installs it) and is skipped where it is missing; the missing-tool tests hide it by
pointing PATH at an empty folder.
"""
from __future__ import annotations

import json
import os
import shutil

import numba
import pytest

from sphsolid.cli import main
from sphsolid.errors import ExitCode
from test_mesh import make_run


@pytest.fixture(autouse=True)
def keep_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_scene_frames_the_container_and_includes_the_meshes(tmp_path, capsys):
    from sphsolid.surface.meshing import RunOutput, frame_record
    from sphsolid.surface.povray import camera, pov_scene

    out = make_run(tmp_path)
    assert main(["mesh", str(out), "--frames", "0", "--jobs", "1", "--quiet"]) == ExitCode.OK
    run = RunOutput(out)
    text = pov_scene(run, 0, frame_record(run, 0), 64, 48)
    assert '#include "meshes/water_00000.inc"' in text
    assert '#include "meshes/duck_00000.inc"' in text
    assert "ior 1.33" in text and "ior 1.5" in text  # water, glass box
    assert text.count("{") == text.count("}")
    # every corner of the container is inside the camera's view
    import numpy as np

    lo, hi = np.array([-0.16, -0.12, 0.0]), np.array([0.16, 0.12, 0.24])
    eye, at = camera(lo, hi, 64, 48)
    fwd = (at - eye) / np.linalg.norm(at - eye)
    right = np.cross(fwd, [0, 0, 1])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    tx = np.tan(np.radians(20))
    for c in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3):
        p = c - eye
        assert abs(p @ right) < tx * (p @ fwd)
        assert abs(p @ up) < tx * 48 / 64 * (p @ fwd)


def test_a_material_s_color_sets_its_solid_colour_and_fluid_tint(tmp_path, capsys):
    """``materials[].color`` replaces the palette colour of a solid and the tint of a
    fluid, and is part of the record a picture is made from (a new colour, a new picture)."""
    import tomllib

    import tomli_w

    from sphsolid.surface.meshing import RunOutput, frame_record
    from sphsolid.surface.povray import _render_record, pov_scene

    out = make_run(tmp_path)
    assert main(["mesh", str(out), "--frames", "0", "--jobs", "1", "--quiet"]) == ExitCode.OK
    plain = RunOutput(out)
    before = pov_scene(plain, 0, frame_record(plain, 0), 64, 48)
    data = tomllib.loads((out / "scene.toml").read_text(encoding="utf-8"))
    kinds = {m["name"]: m.get("kind", "fluid") for m in data["materials"]}
    for m in data["materials"]:
        m["color"] = [0.1, 0.2, 0.3] if kinds[m["name"]] == "solid" else [0.6, 0.7, 0.8]
    (out / "scene.toml").write_text(tomli_w.dumps(data), encoding="utf-8")
    run = RunOutput(out)
    text = pov_scene(run, 0, frame_record(run, 0), 64, 48)
    assert "color rgb <0.1, 0.2, 0.3>" in text and "color rgb <0.1, 0.2, 0.3>" not in before
    assert "rgbf <0.6, 0.7, 0.8, 0.94>" in text
    assert _render_record(run, 0, 64, 48, 0.0)["colors"]["water"] == [0.6, 0.7, 0.8]
    assert "colors" not in _render_record(plain, 0, 64, 48, 0.0)


def test_floor_scene_has_no_glass_box(tmp_path):
    from sphsolid.surface.meshing import RunOutput
    from sphsolid.surface.povray import pov_scene

    out = make_run(tmp_path, container="floor")
    text = pov_scene(RunOutput(out), 0, {"meshes": []}, 64, 48)
    assert "ior 1.5" not in text and "plane" in text


@pytest.mark.skipif(shutil.which("povray") is None, reason="POV-Ray (Debian package povray) "
                                                           "is not installed")
def test_tiny_frame_renders_to_a_png(tmp_path, capsys):
    out = make_run(tmp_path)
    rc = main(["render", str(out), "--frames", "1", "--width", "64", "--height", "48",
               "--jobs", "1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == ExitCode.OK, err
    png = out / "render" / "frame_00001.png"
    assert png.stat().st_size > 100
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "meshes" / "frame_00001.json").is_file()  # meshed on the way
    assert not (out / "render" / "frame_00000.png").exists()
    before = png.stat().st_mtime_ns
    assert main(["render", str(out), "--frames", "1", "--width", "64", "--height", "48",
                 "--jobs", "1", "--quiet"]) == ExitCode.OK
    assert png.stat().st_mtime_ns == before  # done: skipped



@pytest.mark.skipif(shutil.which("povray") is None, reason="POV-Ray (Debian package povray) "
                                                           "is not installed")
def test_a_picture_is_redone_for_new_particles_or_new_picture_settings(tmp_path, capsys):
    """A picture is current only for the picture settings and the mesh record it was made
    from (``render/frame_NNNNN.json``): a particle file written again (``sphsolid run
    --overwrite``) gets a new picture, and so does a new ``--width`` or ``--antialias``; a
    check on the PNG's age against its mesh record alone would skip them."""
    import meshio
    import numpy as np

    from sphsolid.state import Kind

    out = make_run(tmp_path)
    png = out / "render" / "frame_00001.png"

    def render(*extra):
        rc = main(["render", str(out), "--frames", "1", "--width", "64", "--height", "48",
                   "--jobs", "1", "--quiet", *extra])
        assert rc == ExitCode.OK, capsys.readouterr().err
        return png.read_bytes()

    first = render()
    assert render() == first and capsys.readouterr().err == ""
    # the duck 3 cm higher in frame 1, as a run written again would have it
    f1 = out / "particles" / "frame_00001.vtu"
    m = meshio.read(f1)
    m.points[m.point_data["kind"] == int(Kind.SOLID), 2] += 0.03
    meshio.write(f1, m)
    moved = render()
    assert moved != first
    rec = json.loads((out / "render" / "frame_00001.json").read_text())
    assert rec["meshes"]["source"]["bytes"] == f1.stat().st_size
    stamp = png.stat().st_mtime_ns
    render("--antialias", "0.3")  # other picture settings (default 0): rendered again
    assert png.stat().st_mtime_ns != stamp
    assert json.loads((out / "render" / "frame_00001.json").read_text())["antialias"] == 0.3
    render("--width", "80")
    from PIL import Image

    assert Image.open(png).size == (80, 48)
    stamp = png.stat().st_mtime_ns
    render("--width", "80")
    assert png.stat().st_mtime_ns == stamp  # the same settings again: skipped
    assert np.asarray(Image.open(png)).std() > 0.0


def test_render_without_povray_exits_with_the_tool_code(tmp_path, capsys, monkeypatch):
    out = make_run(tmp_path)
    empty = tmp_path / "empty_bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    rc = main(["render", str(out)])
    err = capsys.readouterr().err
    assert rc == ExitCode.TOOL == 7
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "POV-Ray" in lines[0] and "apt-get install -y povray" in lines[0]
    assert "Traceback" not in err
    assert not (out / "render").exists()
    # a usage error is exit 2 whatever is installed (the parser runs before the tool
    # check and its exit 7)
    assert main(["render", str(out), "--width", "10"]) == 2
    assert "--width" in capsys.readouterr().err


def test_video_without_ffmpeg_exits_with_the_tool_code(tmp_path, capsys, monkeypatch):
    out = make_run(tmp_path)
    only = tmp_path / "only_povray"
    only.mkdir()
    fake = only / "povray"  # a stand-in: the check must fail on ffmpeg before any render
    fake.write_text("#!/bin/sh\nexit 1\n")
    os.chmod(fake, 0o755)
    monkeypatch.setenv("PATH", str(only))
    rc = main(["render", str(out), "--video"])
    err = capsys.readouterr().err
    assert rc == ExitCode.TOOL
    assert len(err.strip().splitlines()) == 1 and "ffmpeg" in err


def test_a_scene_s_render_table_places_the_camera(tmp_path, capsys):
    """``[render]``: ``azimuth``/``elevation``/``angle`` move the default camera, ``eye`` and
    ``look_at`` place it; a camera the scene sets is part of a picture's record."""
    import tomllib

    import tomli_w

    from sphsolid.surface.meshing import RunOutput, frame_record
    from sphsolid.surface.povray import _pov, _render_record, pov_scene

    out = make_run(tmp_path)
    assert main(["mesh", str(out), "--frames", "0", "--jobs", "1", "--quiet"]) == ExitCode.OK
    plain = RunOutput(out)
    assert "camera" not in _render_record(plain, 0, 64, 48, 0.0)
    assert "up y angle 40 }" in pov_scene(plain, 0, frame_record(plain, 0), 64, 48)
    data = tomllib.loads((out / "scene.toml").read_text(encoding="utf-8"))
    data["render"] = {"eye": [0.5, -0.5, 0.4], "look_at": [0.0, 0.0, 0.05], "angle": 60.0}
    (out / "scene.toml").write_text(tomli_w.dumps(data), encoding="utf-8")
    run = RunOutput(out)
    text = pov_scene(run, 0, frame_record(run, 0), 64, 48)
    assert f"location {_pov((0.5, -0.5, 0.4))} look_at {_pov((0.0, 0.0, 0.05))}" in text
    assert "up y angle 60 }" in text
    assert _render_record(run, 0, 64, 48, 0.0)["camera"]["eye"] == [0.5, -0.5, 0.4]


def test_a_camera_looking_straight_down_is_refused(tmp_path, capsys):
    import tomllib

    import tomli_w

    out = make_run(tmp_path)
    data = tomllib.loads((out / "scene.toml").read_text(encoding="utf-8"))
    data["render"] = {"eye": [0.0, 0.0, 1.0], "look_at": [0.0, 0.0, 0.0]}
    path = tmp_path / "down.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    assert main(["validate", str(path)]) == ExitCode.SCENE
    assert "render.look_at" in capsys.readouterr().err


def test_gif_joins_the_rendered_frames(tmp_path):
    """``render --gif``: the frames' PNGs in order, scaled to ``--gif-width``, looping,
    at the scene's frame rate; written under a temporary name and renamed."""
    from PIL import Image

    from sphsolid.surface.povray import join_gif

    rdir = tmp_path / "render"
    rdir.mkdir()
    for k, shade in zip((3, 4, 5), (0, 120, 240)):
        Image.new("RGB", (64, 48), (shade, 255 - shade, 90)).save(rdir / f"frame_{k:05d}.png")
    dst = join_gif(tmp_path, [3, 4, 5], fps=25.0, width=32)
    assert dst == rdir / "video.gif" and not list(rdir.glob(".*part*"))
    gif = Image.open(dst)
    assert gif.format == "GIF" and gif.size == (32, 24) and gif.n_frames == 3
    assert gif.info["loop"] == 0 and gif.info["duration"] == 40
    colours = []
    for i in range(3):
        gif.seek(i)
        colours.append(gif.convert("RGB").getpixel((5, 5)))
    assert [c[0] for c in colours] == sorted(c[0] for c in colours)  # frame order kept
