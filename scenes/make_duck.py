"""Make the duck mesh of the paper's scenes: ``python scenes/make_duck.py`` writes
``scenes/meshes/duck.obj``.

The duck is a smooth union of three analytic pieces (body, head, beak), each an ellipsoid,
cut flat at the bottom so it rests on a floor. Its implicit function is sampled on a grid
and the zero level set is extracted by marching cubes (scikit-image); trimesh checks it is
closed and writes it. Units: m; the duck is about 0.2 m long, its bottom at z = 0, its
body centred on x = y = 0, looking along +x.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

PIECES = [  # centre (m), semi-axes (m)
    ((0.0, 0.0, 0.050), (0.085, 0.060, 0.050)),    # body
    ((0.055, 0.0, 0.115), (0.038, 0.036, 0.036)),  # head
    ((0.100, 0.0, 0.108), (0.030, 0.016, 0.009)),  # beak
]
BLEND = 0.012   # m, smooth-union radius
FLAT = 0.004    # m: the bottom is cut at this height, then lowered to z = 0


def duck_field(p: np.ndarray) -> np.ndarray:
    """Approximate signed distance [m]: negative inside the duck."""
    d = None
    for c, r in PIECES:
        q = (p - np.asarray(c)) / np.asarray(r)
        di = (np.linalg.norm(q, axis=-1) - 1.0) * min(r)
        if d is None:
            d = di
        else:  # polynomial smooth minimum (Quilez)
            h = np.clip(0.5 + 0.5 * (di - d) / BLEND, 0.0, 1.0)
            d = di * (1 - h) + d * h - BLEND * h * (1 - h)
    return np.maximum(d, FLAT - p[..., 2])


def make_duck(cell: float = 0.004):
    import trimesh
    from skimage.measure import marching_cubes

    lo = np.array([-0.11, -0.08, FLAT - 2.5 * cell])  # no grid node on the flat cut
    hi = np.array([0.15, 0.08, 0.17])
    axes = [np.arange(a, b + cell, cell) for a, b in zip(lo, hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    field = duck_field(grid)
    # the field is high outside; 'descent' then winds faces outward (checked below)
    v, f, _, _ = marching_cubes(field, level=0.0, spacing=(cell, cell, cell),
                                gradient_direction="descent")
    v = v + lo - np.array([0.0, 0.0, FLAT])
    mesh = trimesh.Trimesh(v, f, process=True)
    if mesh.volume < 0:
        mesh.invert()
    if not mesh.is_watertight:
        raise RuntimeError("duck mesh is not closed")
    return mesh


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "meshes" / "duck.obj"))
    ap.add_argument("--cell", type=float, default=0.004, help="grid cell [m]")
    args = ap.parse_args(argv)
    mesh = make_duck(args.cell)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    mesh.export(args.out)
    lo, hi = mesh.bounds
    print(f"{args.out}: {len(mesh.faces)} triangles, volume {mesh.volume * 1e6:.0f} cm^3, "
          f"bounds {np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
