"""The shipped duck mesh is what scenes/make_duck.py makes: closed, outward, same volume."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from sphsolid.geometry.mesh import load_closed_mesh

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def test_make_duck_regenerates_the_shipped_closed_mesh():
    spec = importlib.util.spec_from_file_location("make_duck", SCENES / "make_duck.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mesh = mod.make_duck()
    assert mesh.is_watertight and mesh.volume > 0
    v, f = load_closed_mesh(SCENES / "meshes" / "duck.obj")
    import trimesh

    shipped = trimesh.Trimesh(v, f, process=False)
    assert abs(shipped.volume - mesh.volume) < 1e-3 * mesh.volume
    assert np.allclose(shipped.bounds, mesh.bounds, atol=1e-6)
    # body, head and beak: about 0.21 m long, flat bottom at z = 0
    lo, hi = mesh.bounds
    assert abs(lo[2]) < 1e-9 and 0.2 < hi[0] - lo[0] < 0.23
