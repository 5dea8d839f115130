"""Smoothing of colour-field surfaces with feature weights (docs/physics.md (Surface
extraction)).

Marching cubes on a particle colour field gives a surface with a bump over every
outermost particle (the "cellophane" of a resting pool) and grid facets. The filters work
on the mesh's vertex graph (vertices joined by an edge):

* **positions**: ``iterations`` weighted Laplacian steps, each moving every vertex by
  ``beta w_i (mean of its neighbours - x_i)`` with ``beta = 1/2`` (splashsurf's
  smoothing, Löschner, Böttcher, Jeske & Bender 2023, with its step halved).
* **feature weights** ``w_i``, as splashsurf computes them: each particle's weighted
  neighbour count ``n_j = sum_k (1 - r_jk^2 / H^2)`` over the particles within the
  support radius H (itself included), interpolated to the vertex with the normalised SPH
  interpolation ``sum_j V_j n_j W / sum_j V_j W``, divided by the count of a particle
  inside a cubic lattice of spacing d (13.5 at H = 2 d, where splashsurf uses 13) and
  clipped to 1, then passed through the smoothstep ``6x^5 - 15x^4 + 10x^3``. Vertices
  over the bulk move; those over a thin jet, a sheet or a lone drop, whose particles have
  few neighbours, hardly do, so smoothing does not erase them.
* **pinned vertices** (weight 0): where the fluid meets a container wall, so that the
  edge between a pool's top and the glass stays sharp instead of drooping.
* **volume**: a Laplacian step shrinks a curved surface (splashsurf's 25 steps take 1.4%
  off hydrostatic_tank's pool). Each connected piece is then moved along its vertex
  normals by ``(V_before - V_after) / A`` (twice), which gives its volume back to second
  order. This departs from splashsurf: the pieces keep the volume of their colour field.
* **normals**: the area-weighted normals of the smoothed mesh, then ``normal_iterations``
  rounds of replacing each by the normalised sum of its own and its neighbours'.

Every vertex is written by one thread from the previous iteration's positions, in a
fixed order, so the result does not depend on the thread count.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: the Laplacian step (splashsurf's is 1)
BETA = 0.5


def vertex_graph(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """(start, index): the CSR lists of each vertex's edge neighbours, sorted."""
    f = np.asarray(faces, dtype=np.int64)
    a = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    b = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    key = np.unique(a * n_vertices + b)
    src, dst = key // n_vertices, key % n_vertices
    start = np.zeros(n_vertices + 1, dtype=np.int64)
    np.add.at(start, src + 1, 1)
    return np.cumsum(start), dst.astype(np.int64)


@njit(cache=True, parallel=True)
def _umbrella_step(x, out, start, index, weights, factor):
    for i in prange(x.shape[0]):
        s, e = start[i], start[i + 1]
        if e == s:
            for c in range(3):
                out[i, c] = x[i, c]
            continue
        inv = 1.0 / (e - s)
        f = factor * weights[i]
        for c in range(3):
            m = 0.0
            for q in range(s, e):
                m += x[index[q], c]
            out[i, c] = x[i, c] + f * (m * inv - x[i, c])


def laplacian(vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray,
              iterations: int, graph=None) -> np.ndarray:
    """The vertices after ``iterations`` weighted Laplacian steps of size ``BETA``."""
    x = np.ascontiguousarray(vertices, dtype=np.float64).copy()
    if iterations <= 0 or len(faces) == 0:
        return x
    start, index = vertex_graph(faces, len(x)) if graph is None else graph
    w = np.ascontiguousarray(weights, dtype=np.float64)
    y = np.empty_like(x)
    for _ in range(int(iterations)):
        _umbrella_step(x, y, start, index, w, BETA)
        x, y = y, x
    return x


def _piece_volumes(vertices, faces, labels, pieces, movable):
    """(volume [m^3], movable area [m^2]) of each connected piece; a face's area counts
    by the share of its corners that may move."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    lab = labels[faces[:, 0]]
    vol = np.bincount(lab, weights=np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0,
                      minlength=pieces)
    share = movable[faces].sum(axis=1) / 3.0
    area = np.bincount(lab, weights=share * 0.5 * np.linalg.norm(np.cross(b - a, c - a),
                                                                 axis=1), minlength=pieces)
    return vol, area


def restore_volumes(before: np.ndarray, after: np.ndarray, faces: np.ndarray,
                    graph, movable=None, rounds: int = 2) -> np.ndarray:
    """``after`` with each connected piece's ``movable`` vertices (default all) moved
    along their normals until the piece has the volume it had in ``before``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    from .field import vertex_normals

    start, index = graph
    n = len(before)
    movable = np.ones(n, bool) if movable is None else np.asarray(movable, bool)
    adj = csr_matrix((np.ones(len(index)), index, start), shape=(n, n))
    pieces, labels = connected_components(adj, directed=False)
    want, _ = _piece_volumes(before, faces, labels, pieces, movable)
    x = after
    for _ in range(rounds):
        have, area = _piece_volumes(x, faces, labels, pieces, movable)
        offset = np.where(area > 0, (want - have) / np.where(area > 0, area, 1.0), 0.0)
        step = offset[labels][:, None] * vertex_normals(x, faces)
        x = x + np.where(movable[:, None], step, 0.0)
    return x


@njit(cache=True, parallel=True)
def _normal_step(n, out, start, index):
    for i in prange(n.shape[0]):
        a0, a1, a2 = n[i, 0], n[i, 1], n[i, 2]
        for q in range(start[i], start[i + 1]):
            j = index[q]
            a0 += n[j, 0]
            a1 += n[j, 1]
            a2 += n[j, 2]
        length = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if length > 0.0:
            out[i, 0], out[i, 1], out[i, 2] = a0 / length, a1 / length, a2 / length
        else:
            out[i, 0], out[i, 1], out[i, 2] = n[i, 0], n[i, 1], n[i, 2]


def smooth_normals(normals: np.ndarray, faces: np.ndarray, iterations: int,
                   graph=None) -> np.ndarray:
    n = np.ascontiguousarray(normals, dtype=np.float64).copy()
    if iterations <= 0 or len(faces) == 0:
        return n
    start, index = vertex_graph(faces, len(n)) if graph is None else graph
    m = np.empty_like(n)
    for _ in range(int(iterations)):
        _normal_step(n, m, start, index)
        n, m = m, n
    return n


def _pairs(a: np.ndarray, b: np.ndarray | None, radius: float):
    """(i, j, r) of every pair within ``radius``: i in a, j in b (or in a itself)."""
    from scipy.spatial import cKDTree

    ta = cKDTree(a)
    tb = ta if b is None else cKDTree(b)
    pairs = ta.sparse_distance_matrix(tb, radius, output_type="ndarray")  # zeros kept
    return pairs["i"].astype(np.int64), pairs["j"].astype(np.int64), pairs["v"]


def lattice_count(d: float, H: float) -> float:
    """``sum_k (1 - r_k^2 / H^2)`` over a cubic lattice of spacing d (itself included)."""
    n = int(math.ceil(H / d))
    g = np.arange(-n, n + 1) * d
    r2 = (g[:, None, None] ** 2 + g[None, :, None] ** 2 + g[None, None, :] ** 2).ravel()
    return float(np.sum(np.clip(1.0 - r2 / (H * H), 0.0, None)))


def feature_weights(vertices: np.ndarray, points: np.ndarray, volumes: np.ndarray,
                    H: float, d: float) -> np.ndarray:
    """Per-vertex smoothing weights in [0, 1] (module docstring)."""
    points = np.asarray(points, dtype=np.float64)
    if len(vertices) == 0 or len(points) == 0:
        return np.zeros(len(vertices))
    i, _, r = _pairs(points, None, H)  # each particle with itself too
    count = np.bincount(i, weights=np.clip(1.0 - (r / H) ** 2, 0.0, None),
                        minlength=len(points))
    vi, pj, vr = _pairs(np.asarray(vertices, dtype=np.float64), points, H)
    wv = np.asarray(volumes, dtype=np.float64)[pj] * _cubic(vr, H)
    num = np.bincount(vi, weights=wv * count[pj], minlength=len(vertices))
    den = np.bincount(vi, weights=wv, minlength=len(vertices))
    n = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    x = np.clip(n / lattice_count(d, H), 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def _cubic(r: np.ndarray, H: float) -> np.ndarray:
    """The cubic spline W(r, H) of ``sphsolid.kernels`` (support H), vectorised."""
    q = r / H
    norm = 8.0 / (math.pi * H ** 3)
    inner = 1.0 + q * q * (6.0 * q - 6.0)
    t = np.clip(1.0 - q, 0.0, None)
    return norm * np.where(q <= 0.5, inner, 2.0 * t * t * t)


def wall_contact(vertices: np.ndarray, lower, upper, walled, d: float) -> np.ndarray:
    """Vertices within d/4 of a wall face of the container (``walled[axis, side]``)."""
    near = np.zeros(len(vertices), dtype=bool)
    for axis in range(3):
        if walled[axis][0]:
            near |= vertices[:, axis] < lower[axis] + 0.25 * d
        if walled[axis][1]:
            near |= vertices[:, axis] > upper[axis] - 0.25 * d
    return near


def smooth_surface(mesh, points, volumes, H: float, d: float, iterations: int,
                   normal_iterations: int, pinned=None):
    """The surface with its vertices and normals smoothed (module docstring); the
    particles it was made from give the feature weights; ``pinned`` vertices (a boolean
    mask, e.g. :func:`wall_contact`) stay where they are."""
    from .field import SurfaceMesh, vertex_normals

    if mesh.empty or (iterations <= 0 and normal_iterations <= 0):
        return mesh
    graph = vertex_graph(mesh.faces, len(mesh.vertices))
    v = mesh.vertices
    if iterations > 0:
        w = feature_weights(v, points, volumes, H, d)
        if pinned is not None:
            w = np.where(pinned, 0.0, w)
        v = restore_volumes(v, laplacian(v, mesh.faces, w, iterations, graph), mesh.faces,
                            graph, None if pinned is None else ~np.asarray(pinned, bool))
    n = vertex_normals(v, mesh.faces) if iterations > 0 else mesh.normals
    return SurfaceMesh(v, mesh.faces, smooth_normals(n, mesh.faces, normal_iterations, graph))
