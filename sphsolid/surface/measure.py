"""Measures of closed, outward-wound triangle meshes (SI units: m, m^2, m^3, degrees).

Used by the surface tests and ``benchmarks/surface_quality.py`` to compare
reconstructions: enclosed volume, connected pieces, the area of a plane section (a jet's
radius), and how far face normals tilt from a direction (a resting pool's flatness).
"""
from __future__ import annotations

import numpy as np


def volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume [m^3] (divergence theorem; positive for outward winding)."""
    a, b, c = (np.asarray(vertices, float)[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def components(faces: np.ndarray, n_vertices: int) -> int:
    """Connected pieces (faces that share a vertex are connected)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(faces) == 0:
        return 0
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    g = coo_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices))
    used = np.zeros(n_vertices, bool)
    used[faces.ravel()] = True
    _, labels = connected_components(g, directed=False)
    return len(np.unique(labels[used]))


def section_area(vertices: np.ndarray, faces: np.ndarray, origin, normal,
                 radius: float = np.inf) -> float:
    """Area [m^2] of the mesh's section by the plane through ``origin`` with unit
    ``normal``, counting only the outline within ``radius`` of ``origin`` (one jet among
    other water). Each face the plane cuts gives one outline segment, oriented by the
    face's outward normal; the area is the shoelace sum over the segments."""
    v = np.asarray(vertices, float) - np.asarray(origin, float)
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    helper = np.eye(3)[np.argmin(np.abs(n))]
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    tri = v[faces]
    s = tri @ n                                   # signed heights of the corners
    cut = (s.min(axis=1) < 0) & (s.max(axis=1) > 0)
    tri, s = tri[cut], s[cut]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    pts = np.zeros((len(tri), 2, 3))
    count = np.zeros(len(tri), int)
    for k in range(3):
        a, b = tri[:, k], tri[:, (k + 1) % 3]
        sa, sb = s[:, k], s[:, (k + 1) % 3]
        cross = (sa < 0) != (sb < 0)
        t = np.where(cross, sa / np.where(cross, sa - sb, 1.0), 0.0)
        p = a + (b - a) * t[:, None]
        put = np.flatnonzero(cross & (count < 2))
        pts[put, count[put]] = p[put]
        count[put] += 1
    ok = count == 2
    p, q, fn = pts[ok, 0], pts[ok, 1], fn[ok]
    # the outline runs along n x (face normal)'s opposite: outward normal, plane normal and
    # the segment's direction form a right-handed frame for a counter-clockwise outline
    along = np.cross(fn, n)
    flip = np.einsum("ij,ij->i", q - p, along) < 0
    p[flip], q[flip] = q[flip].copy(), p[flip].copy()
    mid = 0.5 * (p + q)
    keep = np.linalg.norm(mid - (mid @ n)[:, None] * n, axis=1) <= radius
    p2 = np.stack([p[keep] @ e1, p[keep] @ e2], axis=1)
    q2 = np.stack([q[keep] @ e1, q[keep] @ e2], axis=1)
    return float(abs(0.5 * np.sum(p2[:, 0] * q2[:, 1] - p2[:, 1] * q2[:, 0])))


def normal_tilt(vertices: np.ndarray, faces: np.ndarray, direction=(0.0, 0.0, 1.0),
                select=None) -> tuple[float, float]:
    """(area-weighted RMS, max) angle [degrees] between the face normals and
    ``direction``, over the faces in ``select`` (a boolean mask; default all), e.g. the
    top of a pool away from its walls."""
    a, b, c = (np.asarray(vertices, float)[faces[:, i]] for i in range(3))
    fn = np.cross(b - a, c - a)
    area = np.linalg.norm(fn, axis=1)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    cos = np.clip(fn @ d / np.where(area > 0, area, 1.0), -1.0, 1.0)
    ang = np.degrees(np.arccos(cos))
    use = area > 0 if select is None else (np.asarray(select, bool) & (area > 0))
    if not use.any():
        return float("nan"), float("nan")
    rms = float(np.sqrt(np.sum(area[use] * ang[use] ** 2) / np.sum(area[use])))
    return rms, float(ang[use].max())
