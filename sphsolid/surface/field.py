"""Colour-field iso-surfaces of particle sets (Müller et al. 2003; docs/physics.md
(Surface extraction)).

The colour field of a set of particles is

    c(x) = sum_j V_j W(|x - x_j|, H)

with the cubic spline kernel W of support radius H (``sphsolid.kernels``, H = support_ratio
* d) and particle volumes ``V_j = m_j / rho_j`` [m^3]. Inside a body at rest c = 1 exactly
with the default cubic kernel set (the masses are calibrated with the density kernel so
that a lattice has its rest density; with ``kernel = "mueller2003"`` that kernel is
poly6, so the cubic field's interior value is 0.990 at H = 2d), it falls to 0 within H of
the last particles, and the surface is the level set ``c = iso``.

Conventions (SI units throughout: positions, spacings and H in m, volumes in m^3):

* **volumes**: ``V_j = m_j / rho_j`` with the frame's densities (``meshing.py``), as in
  Müller 2003 and splashsurf. A particle at a free surface has a truncated kernel sum,
  so a smaller density and a larger volume: the field there reaches further out than
  for ``V = d^3``, and a lone droplet (``rho = m W(0)``) still reaches c = 1 at its centre
  instead of vanishing (with ``V = d^3`` its peak is 1/pi).
* **iso level**: a fraction of the interior value 1. Default 0.6 (the usual 0.5-0.6,
  docs/physics.md (Surface extraction); splashsurf's default 0.6). With ``V = d^3`` the
  field of a half-space of particles is 1/2 exactly on the sampled body's boundary (half
  a spacing beyond the last row), so 0.5 would be right; the free-surface volumes above
  push the surface outwards, and 0.6 pulls it back. Measured on a lattice sphere of
  radius 8 d with ``V = m / rho`` from its own SPH density: volume +2.7% and area +5.8% at
  iso 0.6 (+7.3% and +8.7% at 0.5).
* **grid spacing**: in units of the particle spacing d. Default 0.35 d: inside the
  usual 0.25-0.5 d range and splashsurf's 0.5-0.75 particle radii (0.25-0.375
  d). The same sphere's volume changes by 0.2% between 0.5 d and 0.25 d, so the choice
  is about looks and cost: at 0.5 d silhouettes show grid facets (the cubic kernel of
  support 2 d spans 8 cells), 0.25 d doubles the triangles (and the file and render
  cost) again for little change at 640 x 480.
* **grid**: axis aligned, nodes at integer multiples of the spacing (so a surface does
  not shimmer as its particles' bounding box moves between frames), covering the
  particles' bounding box plus ``H + 2 spacing``: every boundary node is farther than H
  from every particle, the field there is exactly 0 and every surface is closed.
* **winding**: triangles are wound counter-clockwise seen from outside (right-hand
  normal pointing out of the body), so a closed mesh has positive signed volume;
  ``vertex normals`` are unit vectors along -grad c, pointing out.

The field is a *gather* over x-slabs of the grid: each grid plane ``x = x_k`` is filled
by one thread from the particles within H of it, taken in a fixed (x-sorted, stable)
order. No two threads write the same node and every node sums its terms in the same
order, so the field is bit-identical for any Numba thread count.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange


from . import DEFAULT_GRID, DEFAULT_ISO  # noqa: F401  (re-exported)


@njit(cache=True, parallel=True)
def _splat(px, py, pz, vol, lo, h, nx, ny, nz, H):
    """Colour field on the grid ``lo + h * (i, j, k)``; particles sorted by x (``px``).

    The cubic spline is written out (``sphsolid.kernels.w`` with ``CUBIC``, checked in
    tests/cli/test_mesh.py) so the innermost loop needs no division and no call."""
    field = np.zeros((nx, ny, nz), dtype=np.float32)
    H2 = H * H
    inv_h = 1.0 / h
    inv_H = 1.0 / H
    norm = 8.0 / (math.pi * H * H * H)
    for i in prange(nx):
        xk = lo[0] + h * i
        a = np.searchsorted(px, xk - H)
        b = np.searchsorted(px, xk + H)
        plane = field[i]
        for p in range(a, b):
            dx = xk - px[p]
            rem = H2 - dx * dx
            if rem <= 0.0:
                continue
            c = vol[p] * norm
            rr = math.sqrt(rem)
            j0 = max(int(math.ceil((py[p] - rr - lo[1]) * inv_h)), 0)
            j1 = min(int(math.floor((py[p] + rr - lo[1]) * inv_h)), ny - 1)
            for j in range(j0, j1 + 1):
                dy = lo[1] + h * j - py[p]
                rem2 = rem - dy * dy
                if rem2 <= 0.0:
                    continue
                rz = math.sqrt(rem2)
                k0 = max(int(math.ceil((pz[p] - rz - lo[2]) * inv_h)), 0)
                k1 = min(int(math.floor((pz[p] + rz - lo[2]) * inv_h)), nz - 1)
                dxy2 = dx * dx + dy * dy
                z0 = lo[2] - pz[p]
                row = plane[j]
                for k in range(k0, k1 + 1):
                    dz = z0 + h * k
                    r2 = dxy2 + dz * dz
                    if r2 < H2:
                        q = math.sqrt(r2) * inv_H
                        if q <= 0.5:
                            val = 1.0 + q * q * (6.0 * q - 6.0)
                        else:
                            t = 1.0 - q
                            val = 2.0 * t * t * t
                        row[k] += c * val
    return field


@dataclass
class Grid:
    lo: np.ndarray   # m, the node (0, 0, 0)
    spacing: float   # m
    shape: tuple


def grid_for(points: np.ndarray, H: float, spacing: float) -> Grid:
    """Grid aligned to multiples of ``spacing`` covering ``points`` plus H + 2 spacing."""
    margin = H + 2.0 * spacing
    lo = np.floor((points.min(axis=0) - margin) / spacing) * spacing
    hi = np.ceil((points.max(axis=0) + margin) / spacing) * spacing
    shape = tuple(int(n) for n in np.rint((hi - lo) / spacing).astype(np.int64) + 1)
    return Grid(lo, spacing, shape)


def colour_field(points, volumes, H: float, spacing: float, grid: Grid | None = None):
    """The colour field of the particles on their own grid, or on ``grid`` (particles
    farther than H from it add nothing and are left out): ``(field[nx, ny, nz], Grid)``."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    volumes = np.ascontiguousarray(volumes, dtype=np.float64)
    g = grid_for(points, H, spacing) if grid is None else grid
    if grid is not None:
        hi = g.lo + g.spacing * (np.asarray(g.shape) - 1)
        near = np.all((points > g.lo - H) & (points < hi + H), axis=1)
        points, volumes = points[near], volumes[near]
    order = np.argsort(points[:, 0], kind="stable")
    p = points[order]
    field = _splat(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                   np.ascontiguousarray(p[:, 2]), volumes[order], g.lo, float(g.spacing),
                   g.shape[0], g.shape[1], g.shape[2], float(H))
    return field, g


def touching_field(field, others, iso: float):
    """The field whose ``iso`` surface meets the surfaces of touching phases.

    Where a phase touches another (or a wall), both colour fields are about 1/2 on the
    plane between their outermost particles, so each phase's ``c = iso`` surface (iso 0.6)
    stops short of that plane and the two surfaces leave a gap between them (about
    0.26 d between the layers of two_fluids, a reflective band in the renders; water
    0.1 d off the glass). ``f = c (1 + k c_o)`` with ``k = 2 (2 iso - 1)``
    and ``c_o`` the colour field of everything else (clipped to 1) is ``c`` where nothing
    else is near (a free surface keeps its iso surface) and ``iso`` on the midplane of a
    full contact (c = c_o = 1/2), so touching surfaces meet there.
    """
    k = np.float32(2.0 * (2.0 * iso - 1.0))
    return field * (np.float32(1.0) + k * np.minimum(others, np.float32(1.0)))


@dataclass
class SurfaceMesh:
    """A triangle mesh in m: ``vertices (V, 3)``, ``faces (F, 3)`` wound outward,
    unit outward ``normals (V, 3)``."""

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


@njit(cache=True)
def _vertex_normals(vertices, faces):
    n = np.zeros(vertices.shape, dtype=np.float64)
    for c in range(3):  # corner 0 of every face, then 1, then 2: a fixed order
        for f in range(faces.shape[0]):
            a, b, d = faces[f, 0], faces[f, 1], faces[f, 2]
            e0 = vertices[b, 0] - vertices[a, 0]
            e1 = vertices[b, 1] - vertices[a, 1]
            e2 = vertices[b, 2] - vertices[a, 2]
            g0 = vertices[d, 0] - vertices[a, 0]
            g1 = vertices[d, 1] - vertices[a, 1]
            g2 = vertices[d, 2] - vertices[a, 2]
            v = faces[f, c]
            n[v, 0] += e1 * g2 - e2 * g1  # |e x g| = 2 * area: area weighting
            n[v, 1] += e2 * g0 - e0 * g2
            n[v, 2] += e0 * g1 - e1 * g0
    for v in range(n.shape[0]):
        length = math.sqrt(n[v, 0] ** 2 + n[v, 1] ** 2 + n[v, 2] ** 2)
        if length > 0.0:
            n[v, 0] /= length
            n[v, 1] /= length
            n[v, 2] /= length
    return n


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of an outward-wound mesh (summed serially)."""
    return _vertex_normals(np.ascontiguousarray(vertices, dtype=np.float64),
                           np.ascontiguousarray(faces, dtype=np.int64))


def iso_surface(points, volumes, H: float, spacing: float, iso: float = DEFAULT_ISO,
                others=None) -> SurfaceMesh:
    """The closed ``c = iso`` surface of the particles (outward winding and normals).
    ``others``: ``(points, volumes)`` of every other particle (other phases, walls), so
    that the surface meets theirs where they touch (:func:`touching_field`)."""
    from skimage.measure import marching_cubes

    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return SurfaceMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3)))
    field, g = colour_field(points, volumes, H, spacing)
    if others is not None and len(others[0]):
        from .smoothing import near

        # only the others within 2 H of a particle add to the field where c > 0 (a node
        # within H of a particle), and elsewhere c (1 + k c_o) = 0 whatever c_o is
        ox = np.asarray(others[0], dtype=np.float64)
        keep = near(ox, points, 2.0 * H)
        field = touching_field(field, colour_field(ox[keep], np.asarray(others[1])[keep], H,
                                                   spacing, g)[0], iso)
    if not field.max() > iso:
        return SurfaceMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3)))
    # The field is high inside. With gradient_direction='ascent' scikit-image winds the
    # triangles counter-clockwise seen from outside and its normals point out (down the
    # field's gradient); tests/cli/test_mesh.py checks both on a sphere.
    v, f, nrm, _ = marching_cubes(field, level=iso, spacing=(spacing,) * 3,
                                  gradient_direction="ascent", allow_degenerate=False,
                                  method="lewiner")
    v = v.astype(np.float64) + g.lo
    nrm = np.asarray(nrm, dtype=np.float64)
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    bad = length[:, 0] < 1e-12
    nrm = nrm / np.where(length > 1e-12, length, 1.0)
    if bad.any():  # a vertex where the grid gradient vanishes: use the faces' normal
        nrm[bad] = vertex_normals(v, f.astype(np.int64))[bad]
    return SurfaceMesh(v, f.astype(np.int64), nrm)
