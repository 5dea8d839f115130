"""Closed triangle meshes: loading (OBJ/STL/PLY through trimesh), checks, inside test.

The inside test is the generalised winding number (Jacobson, Kavan & Sorkine-Hornung 2013,
"Robust inside-outside segmentation using generalized winding numbers", SIGGRAPH 2013):
the solid angle of every triangle seen from the point (Van Oosterom & Strackee 1983),
summed and divided by 4 pi. It is 1 inside a closed, outward-wound mesh and 0 outside,
needs no spatial index, and is exact for the closed meshes we accept.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit, prange


class MeshError(Exception):
    """A mesh file that cannot be used as a closed body."""


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes (hex): what run.json records of a body's mesh file and
    what ``sphsolid mesh`` checks it against."""
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_closed_mesh(path, scale: float = 1.0, translate=(0.0, 0.0, 0.0)):
    """Vertices [m] and faces of a closed mesh, outward wound; raise MeshError otherwise."""
    path = Path(path)
    try:
        found = path.is_file()
    except (OSError, ValueError):  # a NUL byte or an over-long name
        found = False
    if not found:
        raise MeshError(f"mesh file {path} does not exist")
    if path.stat().st_size == 0:
        raise MeshError(f"mesh file {path} is empty")
    import trimesh  # ~0.5 s to import: only where a mesh is used

    import warnings

    # numpy's overflow warnings from a vertex at 1e300 m (about ten lines of RuntimeWarning
    # on stderr) are silenced here and the result checked instead
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            mesh = trimesh.load(str(path), force="mesh", process=True)
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise MeshError(f"cannot read mesh {path}: {exc}") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise MeshError(f"mesh file {path} has no triangles")
        if not np.isfinite(mesh.vertices).all() or np.abs(mesh.vertices).max() > 1e12:
            raise MeshError(f"mesh {path} has a vertex that is not finite or farther than "
                            f"1e12 units from the origin")
        if not mesh.is_watertight:
            raise MeshError(f"mesh {path} is not closed (watertight): it has holes or open "
                            f"edges")
        if mesh.volume < 0:
            mesh.invert()
        if not abs(mesh.volume) > 0:
            raise MeshError(f"mesh {path} encloses no volume")
    v = np.asarray(mesh.vertices, dtype=np.float64) * scale + np.asarray(translate, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    return v, f


@njit(cache=True, parallel=True)
def winding_numbers(points, vertices, faces):
    """Generalised winding number of every point with respect to the triangle mesh."""
    out = np.zeros(points.shape[0])
    for p in prange(points.shape[0]):
        px = points[p, 0]
        py = points[p, 1]
        pz = points[p, 2]
        total = 0.0
        for t in range(faces.shape[0]):
            # scalars, not 3-vectors: an array expression here allocates on every face
            # (duck.obj, 3,960 sites x 12,268 faces, 2 threads: 2.6 s with vectors, 0.6 s)
            ia = faces[t, 0]
            ib = faces[t, 1]
            ic = faces[t, 2]
            a0 = vertices[ia, 0] - px
            a1 = vertices[ia, 1] - py
            a2 = vertices[ia, 2] - pz
            b0 = vertices[ib, 0] - px
            b1 = vertices[ib, 1] - py
            b2 = vertices[ib, 2] - pz
            c0 = vertices[ic, 0] - px
            c1 = vertices[ic, 1] - py
            c2 = vertices[ic, 2] - pz
            la = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            lb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            lc = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
            det = (a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0)
                   + a2 * (b0 * c1 - b1 * c0))
            ab = a0 * b0 + a1 * b1 + a2 * b2
            ac = a0 * c0 + a1 * c1 + a2 * c2
            bc = b0 * c0 + b1 * c1 + b2 * c2
            den = la * lb * lc + ab * lc + ac * lb + bc * la
            total += 2.0 * math.atan2(det, den)
        out[p] = total / (4.0 * math.pi)
    return out
