"""Surface files: binary PLY, Wavefront OBJ and POV-Ray ``mesh2`` includes, written atomically.

Coordinates are the simulation's (SI, metres, right-handed, z up); faces are wound
counter-clockwise seen from outside and carry outward unit vertex normals.

* ``.ply``: binary little-endian; vertex ``x y z nx ny nz`` (float32), faces as
  ``list uchar int vertex_indices``. Blender, Houdini, MeshLab and ParaView read it.
* ``.obj``: text, ``v``/``vn`` lines and ``f a//a b//b c//c`` (1-based, the normal of a
  vertex has the vertex's index).
* ``.inc``: ``#declare NAME = mesh2 { vertex_vectors, normal_vectors, face_indices,
  inside_vector }`` in that order, counts first (POV-Ray requires the order). POV-Ray is
  left-handed with +y up, so a point ``(x, y, z)`` is written ``<x, z, y>``: swapping y
  and z turns the right-handed z-up frame into POV-Ray's without mirroring the picture.
  The meshes are closed, so ``inside_vector`` makes them solid (needed for refraction
  and CSG).
"""
from __future__ import annotations

import numpy as np

from ..io.files import atomic_write, atomic_write_text
from .field import SurfaceMesh


def _rows(fmt: str, arr: np.ndarray) -> str:
    """``fmt`` (one row, newline included) applied to every row of ``arr``."""
    if len(arr) == 0:
        return ""
    return (fmt * len(arr)) % tuple(arr.ravel().tolist())


# PLY and OBJ are written here, not by trimesh's exporters, because those are slower on a
# run's surfaces: building a Trimesh hashes its arrays for its cache, and trimesh's OBJ
# text goes through str.format number by number, where this is one %-format of the whole
# array. The PLY layout is the one trimesh writes (float32 vertices and normals, uchar
# count and int32 indices per face), and trimesh reads both files back (tests/cli/test_mesh.py).
def write_ply(path, mesh: SurfaceMesh, comment: str = "") -> None:
    nv, nf = len(mesh.vertices), len(mesh.faces)
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"comment sphsolid surface, units m, z up{'; ' + comment if comment else ''}\n"
              f"element vertex {nv}\n"
              "property float x\nproperty float y\nproperty float z\n"
              "property float nx\nproperty float ny\nproperty float nz\n"
              f"element face {nf}\nproperty list uchar int vertex_indices\nend_header\n")
    vert = np.hstack([mesh.vertices, mesh.normals]).astype("<f4")
    face = np.zeros(nf, dtype=[("n", "u1"), ("v", "<i4", (3,))])
    face["n"] = 3
    face["v"] = mesh.faces

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(header.encode("ascii"))
            fh.write(vert.tobytes())
            fh.write(face.tobytes())

    atomic_write(path, write)


def obj_text(mesh: SurfaceMesh, comment: str = "") -> str:
    f1 = mesh.faces + 1
    return ("# sphsolid surface, units m, z up" + (f"; {comment}" if comment else "") + "\n"
            + _rows("v %.7g %.7g %.7g\n", mesh.vertices)
            + _rows("vn %.5f %.5f %.5f\n", mesh.normals)
            + _rows("f %d//%d %d//%d %d//%d\n", np.repeat(f1, 2, axis=1)))


def write_obj(path, mesh: SurfaceMesh, comment: str = "") -> None:
    atomic_write_text(path, obj_text(mesh, comment))


def pov_identifier(name: str) -> str:
    """A POV-Ray identifier for a mesh name (letters, digits, underscores; never a keyword)."""
    clean = "".join(ch if ch.isalnum() else "_" for ch in name)
    return "SPH_" + clean


def _pov_block(keyword: str, fmt: str, arr: np.ndarray) -> str:
    """``keyword { count, row, row, ... }`` with the rows comma-separated."""
    rows = _rows(fmt, arr)
    if rows:
        rows = rows[:-2] + "\n"  # no comma after the last row
    return f"  {keyword} {{\n    {len(arr)}{',' if len(arr) else ''}\n{rows}  }}\n"


def pov_mesh2(mesh: SurfaceMesh, identifier: str, comment: str = "") -> str:
    v = mesh.vertices[:, [0, 2, 1]]   # (x, y, z) -> POV-Ray <x, z, y>
    n = mesh.normals[:, [0, 2, 1]]
    return (f"// sphsolid surface, units m, POV-Ray axes <x, z, y>"
            f"{'; ' + comment if comment else ''}\n"
            f"#declare {identifier} = mesh2 {{\n"
            + _pov_block("vertex_vectors", "    <%.7g, %.7g, %.7g>,\n", v)
            + _pov_block("normal_vectors", "    <%.5f, %.5f, %.5f>,\n", n)
            + _pov_block("face_indices", "    <%d, %d, %d>,\n", mesh.faces)
            + "  inside_vector <0, 1, 0>\n}\n")


def write_pov_inc(path, mesh: SurfaceMesh, identifier: str, comment: str = "") -> None:
    atomic_write_text(path, pov_mesh2(mesh, identifier, comment))
