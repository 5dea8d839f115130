"""Particle sampling of bodies on one lattice shared by the whole scene.

Every body is sampled on the simple cubic lattice ``origin + (k + 1/2) d`` anchored at the
container's lower corner, so bodies that touch pack without gaps or overlaps, and an
overlap is simply a lattice site claimed twice.

A solid body placed inside a fluid body carves it: the fluid's sites that a solid claims
are dropped, so the fluid fills around the solid at one spacing from its particles, as
two touching boxes do. Two solids, or two fluids, claiming one site are refused.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import MeshError, load_closed_mesh, winding_numbers


class GeometryError(Exception):
    """A body that cannot be sampled; ``key`` names the scene key at fault."""

    def __init__(self, key: str, message: str):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}")


@dataclass(frozen=True)
class Lattice:
    origin: np.ndarray  # m, the container's lower corner
    spacing: float      # m

    def sites_in_box(self, lower, upper, cells=None):
        """Integer lattice indices (M, 3) of the sites in the half-open box [lower, upper).

        Half-open, so that two boxes sharing a face never claim the same sites (1e-9 d of
        slack absorbs rounding in the corner coordinates). With ``cells`` (the container's
        sites per axis) the box is first clipped to sites -1 .. cells + 1, which lie beyond
        the container whatever its extent: enough to tell that a body sticks out, and
        bounded for any body size."""
        d = self.spacing
        with np.errstate(over="ignore", invalid="ignore"):
            flo = np.ceil((np.asarray(lower, dtype=np.float64) - self.origin) / d - 0.5 - 1e-9)
            fhi = np.ceil((np.asarray(upper, dtype=np.float64) - self.origin) / d - 0.5 - 1e-9)
        if cells is not None:
            # sites -1 and cells + 1 lie beyond the container whatever its extent
            flo = np.clip(flo, -1, np.asarray(cells) + 2)
            fhi = np.clip(fhi, -1, np.asarray(cells) + 2)
        lo = flo.astype(np.int64)
        hi = fhi.astype(np.int64) - 1
        if np.any(hi < lo):
            return np.zeros((0, 3), dtype=np.int64)
        axes = [np.arange(a, b + 1) for a, b in zip(lo, hi)]
        g = np.meshgrid(*axes, indexing="ij")
        return np.stack([a.ravel() for a in g], axis=1)

    def position(self, idx: np.ndarray) -> np.ndarray:
        return self.origin + (idx + 0.5) * self.spacing


#: a mesh this many times larger than the container is taken for one in other units
UNIT_HINT_RATIO = 10.0


def sample_body(body, lattice: Lattice, key: str, cells=None) -> np.ndarray:
    """Lattice indices (M, 3) of the sites inside ``body`` (a schema.Body); ``cells``: see
    :meth:`Lattice.sites_in_box`."""
    d = lattice.spacing
    if body.shape == "box":
        idx = lattice.sites_in_box(body.lower, body.upper, cells)
    elif body.shape == "sphere":
        c = np.asarray(body.center)
        r = body.radius
        idx = lattice.sites_in_box(c - r, c + r, cells)
        p = lattice.position(idx)
        idx = idx[np.sum((p - c) ** 2, axis=1) <= r * r * (1 + 1e-12)]
    elif body.shape == "ellipsoid":
        c = np.asarray(body.center)
        a = np.asarray(body.semi_axes)
        idx = lattice.sites_in_box(c - a, c + a, cells)
        p = lattice.position(idx)
        idx = idx[np.sum(((p - c) / a) ** 2, axis=1) <= 1 + 1e-12]
    elif body.shape == "mesh":
        try:
            v, f = load_closed_mesh(body.file, body.scale, body.translate)
        except MeshError as exc:
            raise GeometryError(f"{key}.file", str(exc)) from None
        size = float((v.max(axis=0) - v.min(axis=0)).max())
        if cells is not None and size > UNIT_HINT_RATIO * float(np.max(cells)) * d:
            # a mesh exported in millimetres (or centimetres) is read as metres
            ratio = size / (float(np.max(cells)) * d)
            raise GeometryError(f"{key}.scale",
                                f"body {body.name!r}: its mesh is {size:.4g} m across "
                                f"after scale = {body.scale:g}, {ratio:.3g} times the "
                                f"container; mesh coordinates are read as metres, so a mesh "
                                f"in millimetres needs scale = 0.001 (centimetres: 0.01)")
        idx = lattice.sites_in_box(v.min(axis=0), v.max(axis=0), cells)
        if len(idx):
            wn = winding_numbers(lattice.position(idx), v, f)
            idx = idx[wn > 0.5]
    else:  # the schema's choices make this unreachable from a scene file
        raise GeometryError(f"{key}.shape", f"unknown shape {body.shape!r}")
    if len(idx) == 0:
        raise GeometryError(key, f"body {body.name!r} contains no lattice site at spacing "
                                 f"{d} m: it is smaller than one particle")
    return idx


def sample_bodies(bodies, lattice: Lattice, container_cells: np.ndarray, container_upper,
                  fluid=None):
    """Sample all bodies; refuse bodies outside the container or overlapping each other.

    ``fluid``: per body, whether its material is a fluid (default: none is). A solid may
    overlap a fluid: the fluid's sites that any solid claims are dropped (carved out),
    whatever the order of the bodies. Two solids, or two fluids, sharing a site are
    refused, as is a fluid left with no site.

    Returns a list of (M_b, 3) position arrays [m], one per body (a fluid's carved).
    """
    fluid = np.zeros(len(bodies), dtype=bool) if fluid is None else np.asarray(fluid, bool)
    all_idx = []
    for b, body in enumerate(bodies):
        key = f"bodies[{b}]"
        idx = sample_body(body, lattice, key, container_cells)
        outside = np.any((idx < 0) | (idx >= container_cells), axis=1)
        if np.any(outside):
            p = lattice.position(idx[np.argmax(outside)])
            beyond = lattice.position(idx[outside])
            if np.all(idx >= 0) and np.all(beyond < np.asarray(container_upper)):
                raise GeometryError(key, f"body {body.name!r} reaches a container face that is "
                                         f"not a whole number of particle spacings "
                                         f"({lattice.spacing:g} m) from the lower corner: its "
                                         f"last layer would sit closer than d to the wall; make "
                                         f"the container extent a multiple of the spacing")
            raise GeometryError(key, f"body {body.name!r} extends outside the container "
                                     f"({int(outside.sum())} particles, e.g. at {p.round(6).tolist()} m)")
        all_idx.append(idx)
    if len(all_idx) < 2:
        return [lattice.position(i) for i in all_idx]
    dims = container_cells.astype(np.int64)
    lin = [(i[:, 2] * dims[1] + i[:, 1]) * dims[0] + i[:, 0] for i in all_idx]
    # overlap: a site claimed by two bodies of the same kind (sorted by kind, then site, so
    # that a solid's site shared with a fluid never hides a fluid-fluid or solid-solid pair)
    owner = np.concatenate([np.full(len(l), b) for b, l in enumerate(lin)])
    flat = np.concatenate(lin)
    owner_fluid = fluid[owner]
    order = np.lexsort((owner, flat, owner_fluid))
    f, o, k = flat[order], owner[order], owner_fluid[order]
    dup = np.nonzero((f[1:] == f[:-1]) & (k[1:] == k[:-1]))[0]
    if len(dup):
        a, b = sorted((o[dup[0]], o[dup[0] + 1]))
        n = len(dup)
        raise GeometryError(f"bodies[{b}]", f"body {bodies[b].name!r} overlaps body "
                                            f"{bodies[a].name!r} ({n} shared particle sites)")
    # carving: a fluid keeps the sites no solid claims
    solid_sites = [l for l, fl in zip(lin, fluid) if not fl]
    if solid_sites and fluid.any():
        claimed = np.unique(np.concatenate(solid_sites))
        for b in np.nonzero(fluid)[0]:
            keep = ~np.isin(lin[b], claimed)
            if not keep.any():
                raise GeometryError(f"bodies[{b}]", f"fluid body {bodies[b].name!r} lies "
                                                    f"wholly inside solid bodies: no particle "
                                                    f"of it is left")
            all_idx[b] = all_idx[b][keep]
    return [lattice.position(i) for i in all_idx]
