"""The README's tutorial: the scene it shows is ``scenes/submerged_sphere.toml`` as shipped,
and it runs: the jelly sphere sinks through the water, which stays near its rest density.

The run is the shipped scene cut to 0.2 s (about 900 steps of 4,096 particles, a few
seconds on one thread). Bounds, set from the full 1 s run (the sphere's centre 3.3 cm
lower; the water's compression at most 0.34% on average and 2.4% at one particle): the
centre sinks more than 2 mm by 0.2 s (measured 4.8 mm; the water column under it
compresses by 0.2 mm at most), and in every frame the water's compression
``max(rho/rho0 - 1, 0)`` is under 1% on average and under 3% at every particle.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import meshio
import numba
import numpy as np
import pytest

from sphsolid.cli import main
from sphsolid.errors import ExitCode

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "scenes" / "submerged_sphere.toml"


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_readme_shows_the_tutorial_scene_as_shipped():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Tutorial: your own scene", 1)
    assert len(section) == 2, "the README has no tutorial section"
    block = re.search(r"```toml\n(.*?)```", section[1], re.DOTALL)
    assert block, "the tutorial section shows no TOML block"
    assert block.group(1) == SCENE.read_text(encoding="utf-8"), (
        "the README's tutorial scene differs from scenes/submerged_sphere.toml")
    for command in ("sphsolid validate scenes/submerged_sphere.toml",
                    "sphsolid run scenes/submerged_sphere.toml",
                    "sphsolid mesh out/submerged_sphere",
                    "sphsolid render out/submerged_sphere"):
        assert command in section[1], command


def test_tutorial_scene_runs_and_the_sphere_sinks(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", str(SCENE), "--out", str(out), "--quiet", "--threads", "1",
               "--set", "simulation.end_time=0.2"])
    _, err = capsys.readouterr()
    assert rc == ExitCode.OK, err
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "completed"
    # the sphere carves the water: together they fill the water box's 16 x 16 x 16 sites
    assert rec["particles"]["bodies"] == {"water": 3816, "sphere": 280}
    assert rec["particles"]["moving"] == 16 ** 3
    frames = [meshio.read(f) for f in sorted((out / "particles").glob("frame_*.vtu"))]
    assert len(frames) == 5
    centre = []
    for m in frames:
        kind, rho = m.point_data["kind"], m.point_data["density"]
        water = kind == 0
        squeeze = np.maximum(rho[water] / 1000.0 - 1.0, 0.0)
        assert squeeze.mean() < 0.01 and squeeze.max() < 0.03, (squeeze.mean(), squeeze.max())
        centre.append(float(m.points[kind == 1, 2].mean()))
    assert centre[0] == pytest.approx(0.1, abs=1e-6)
    assert centre[-1] < centre[0] - 0.002, centre
    assert all(f["nan_count"] == 0 and f["out_of_container"] == 0 for f in rec["frames"])
