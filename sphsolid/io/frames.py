"""Particle frames for ParaView: ``OUT/particles/frame_NNNNN.vtu`` (zlib-compressed binary,
float32) and ``OUT/particles.pvd`` listing every frame with its simulated time [s].

Point data per moving particle: ``velocity`` [m/s], ``density`` [kg/m^3], ``pressure`` [Pa],
``kind`` (0 fluid, 1 solid), ``body`` (index into the scene's bodies), ``id`` (stable
particle id). Rows are sorted by id, whatever order the simulation stores the particles
in. Ids are unique and never reused; a fluid particle that left an open domain (outflow)
is absent from the later frames, so match particles across frames by ``id``, not by row.
A frame whose particles have all left has no points; meshio cannot read such a file back
(ParaView can), :func:`read_vtu` can. The walls are written once to ``OUT/walls.vtu``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import layout
from .files import atomic_write, atomic_write_text


def _write_vtu(path, points, point_data) -> None:
    import meshio

    cells = [("vertex", np.arange(len(points), dtype=np.int64).reshape(-1, 1))]
    mesh = meshio.Mesh(np.asarray(points, dtype=np.float32), cells, point_data=point_data)
    atomic_write(path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))


_VTK_TYPES = {"Int8": np.int8, "UInt8": np.uint8, "Int32": np.int32, "Int64": np.int64,
              "Float32": np.float32, "Float64": np.float64}


def read_vtu(path):
    """``(points, point_data)`` of a frame file, also of one with no points (every
    particle left: meshio's reader fails on those), whose arrays are then empty with the
    file's types and components."""
    import xml.etree.ElementTree as ET

    import meshio

    with open(path, "rb") as fh:
        head = fh.read(4096)
    if b'NumberOfPoints="0"' not in head:
        m = meshio.vtu.read(path)
        return m.points, m.point_data
    root = ET.parse(path).getroot()
    piece = root.find("UnstructuredGrid/Piece")
    if piece is None or piece.get("NumberOfPoints") != "0":
        raise ValueError("not a VTU frame")

    def empty(da):
        comps = int(da.get("NumberOfComponents", "1"))
        shape = (0, comps) if comps > 1 else (0,)
        return np.zeros(shape, dtype=_VTK_TYPES[da.get("type")])

    points = np.zeros((0, 3), dtype=np.float32)
    data = {da.get("Name"): empty(da) for da in piece.findall("PointData/DataArray")}
    return points, data


def frame_fields(state) -> dict:
    """Point data of the moving particles, in storage order."""
    s = state.moving
    return {
        "velocity": state.v[s].astype(np.float32),
        "density": state.density[s].astype(np.float32),
        "pressure": state.pressure[s].astype(np.float32),
        "kind": state.kind[s].astype(np.int32),
        "body": state.body[s].astype(np.int32),
        "id": state.id[s].astype(np.int32),
    }


class FrameWriter:
    def __init__(self, out_dir):
        self.out = Path(out_dir)
        self.dir = self.out / layout.PARTICLES
        self.dir.mkdir(parents=True, exist_ok=True)
        self.times: list[tuple[int, float]] = []

    def frame_path(self, k: int) -> Path:
        return self.dir / layout.FRAME.format(k=k)

    def write_walls(self, state) -> None:
        nb = state.n_boundary
        if nb:
            _write_vtu(self.out / layout.WALLS, state.x[:nb],
                       {"volume": state.volume[:nb].astype(np.float32)})

    def write(self, k: int, t: float, state, extra: dict | None = None) -> Path:
        """Frame k; ``extra`` adds per-particle fields (surface normals, curvature)."""
        path = self.frame_path(k)
        fields = frame_fields(state)
        fields.update(extra or {})
        order = state.id_order()  # rows sorted by id
        _write_vtu(path, state.x[state.moving][order],
                   {name: a[order] for name, a in fields.items()})
        self.times.append((k, t))
        self._write_pvd()
        return path

    def _write_pvd(self) -> None:
        rows = "\n".join(
            f'    <DataSet timestep="{t:.9g}" part="0" '
            f'file="{layout.PARTICLES}/{layout.FRAME.format(k=k)}"/>'
            for k, t in self.times)
        text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
        atomic_write_text(self.out / layout.PVD, text)


def write_dump(path, state, ids, reason: str) -> None:
    """The particles named in a failure (``ids``: their storage positions among the moving
    particles, an Unstable's), with every field, for post-mortem in ParaView."""
    ids = np.asarray(ids, dtype=np.int64)
    idx = state.n_boundary + ids
    fields = {k: v[ids] for k, v in frame_fields(state).items()}
    fields["force"] = state.force[idx].astype(np.float32)
    pts = np.nan_to_num(state.x[idx], nan=0.0, posinf=0.0, neginf=0.0)
    _write_vtu(path, pts, fields)
