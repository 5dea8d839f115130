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
* **wall contact**: vertices within d/4 of a container wall are moved onto its plane
  (where water meets the glass its surface is the glass, not a bump over each particle)
  and pinned (weight 0), so that the edge between a pool's top and the glass stays sharp
  instead of drooping.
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
#: where a wall contact is put, in spacings inside the wall's face (0.1 mm at d = 1 cm)
WALL_GAP = 0.01


@njit(cache=True)
def _graph_rows(faces, n_vertices):
    """Each vertex's edge ends as written by its faces (with repeats), CSR."""
    degree = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(faces.shape[0]):
        for c in range(3):
            degree[faces[f, c] + 1] += 2  # the two edges of the face at this corner
    start = np.cumsum(degree)
    fill = start[:-1].copy()
    raw = np.empty(start[-1], dtype=np.int64)
    for f in range(faces.shape[0]):
        for c in range(3):
            a = faces[f, c]
            raw[fill[a]] = faces[f, (c + 1) % 3]
            raw[fill[a] + 1] = faces[f, (c + 2) % 3]
            fill[a] += 2
    return start, raw


@njit(cache=True, parallel=True)
def _dedupe_rows(start, raw, count):
    """Sort each row in place (insertion sort: rows hold about 12 entries) and move its
    distinct entries to its front; ``count[v + 1]`` = how many."""
    for v in prange(start.shape[0] - 1):
        s, e = start[v], start[v + 1]
        for q in range(s + 1, e):
            x = raw[q]
            p = q - 1
            while p >= s and raw[p] > x:
                raw[p + 1] = raw[p]
                p -= 1
            raw[p + 1] = x
        k = 0
        for q in range(s, e):
            if q == s or raw[q] != raw[q - 1]:
                raw[s + k] = raw[q]
                k += 1
        count[v + 1] = k


@njit(cache=True, parallel=True)
def _compact_rows(start, raw, out_start, index):
    for v in prange(start.shape[0] - 1):
        for q in range(out_start[v + 1] - out_start[v]):
            index[out_start[v] + q] = raw[start[v] + q]


def _graph(faces, n_vertices):
    start, raw = _graph_rows(faces, n_vertices)
    count = np.zeros(n_vertices + 1, dtype=np.int64)
    _dedupe_rows(start, raw, count)
    out_start = np.cumsum(count)
    index = np.empty(out_start[-1], dtype=np.int64)
    _compact_rows(start, raw, out_start, index)
    return out_start, index


def vertex_graph(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """(start, index): the CSR lists of each vertex's edge neighbours, ascending."""
    return _graph(np.ascontiguousarray(faces, dtype=np.int64), int(n_vertices))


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


@njit(cache=True)
def _piece_volumes(vertices, faces, labels, pieces, movable):
    """(volume [m^3], movable area [m^2]) of each connected piece; a face's area counts
    by the share of its corners that may move."""
    vol = np.zeros(pieces)
    area = np.zeros(pieces)
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = vertices[a, 0], vertices[a, 1], vertices[a, 2]
        bx, by, bz = vertices[b, 0], vertices[b, 1], vertices[b, 2]
        cx, cy, cz = vertices[c, 0], vertices[c, 1], vertices[c, 2]
        p = labels[a]
        vol[p] += (ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz)
                   + az * (bx * cy - by * cx)) / 6.0
        e0, e1, e2 = bx - ax, by - ay, bz - az
        g0, g1, g2 = cx - ax, cy - ay, cz - az
        n0, n1, n2 = e1 * g2 - e2 * g1, e2 * g0 - e0 * g2, e0 * g1 - e1 * g0
        share = (movable[a] + movable[b] + movable[c]) / 3.0
        area[p] += share * 0.5 * math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    return vol, area


@njit(cache=True)
def pieces_of(start, index):
    """(count, label of each vertex): the connected pieces of the vertex graph, numbered
    in the order of their lowest vertex."""
    n = start.shape[0] - 1
    labels = np.full(n, -1, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    count = 0
    for seed in range(n):
        if labels[seed] >= 0:
            continue
        labels[seed] = count
        top = 0
        stack[0] = seed
        while top >= 0:
            v = stack[top]
            top -= 1
            for q in range(start[v], start[v + 1]):
                u = index[q]
                if labels[u] < 0:
                    labels[u] = count
                    top += 1
                    stack[top] = u
        count += 1
    return count, labels


def restore_volumes(before: np.ndarray, after: np.ndarray, faces: np.ndarray,
                    graph, movable=None, rounds: int = 2, max_offset=None) -> np.ndarray:
    """``after`` with each connected piece's ``movable`` vertices (default all) moved
    along their normals until the piece has the volume it had in ``before``, by at most
    ``max_offset`` [m] per round (default: no bound). The smoothing shrinks a piece by a
    fraction of a particle spacing; a piece that would need more (most of it pinned to a
    wall, or a sliver whose movable area is nearly nothing) keeps what it can take,
    instead of sending its few free vertices far out of the fluid."""
    from .field import vertex_normals

    start, index = graph
    n = len(before)
    movable = np.ones(n, bool) if movable is None else np.asarray(movable, bool)
    pieces, labels = pieces_of(start, index)
    want, _ = _piece_volumes(before, faces, labels, pieces, movable)
    x = after
    for _ in range(rounds):
        have, area = _piece_volumes(x, faces, labels, pieces, movable)
        offset = np.where(area > 0, (want - have) / np.where(area > 0, area, 1.0), 0.0)
        if max_offset is not None:
            offset = np.clip(offset, -max_offset, max_offset)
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


def _cells(points: np.ndarray, H: float):
    """Points binned in cubic cells of side H: (lo, dims, start, order), the points of
    cell c being ``order[start[c]:start[c + 1]]`` in ascending index order."""
    lo = points.min(axis=0) - 1e-9
    dims = np.maximum(np.floor((points.max(axis=0) - lo) / H).astype(np.int64) + 1, 1)
    ijk = np.minimum(np.floor((points - lo) / H).astype(np.int64), dims - 1)
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    order = np.argsort(key, kind="stable")
    start = np.searchsorted(key[order], np.arange(dims.prod() + 1))
    return lo, dims, start.astype(np.int64), order.astype(np.int64)


@njit(cache=True, parallel=True)
def _gather(query, points, values, lo, dims, start, order, H, mode):
    """For each query point: mode 0, ``sum_j (1 - r^2/H^2)`` over the points within H;
    mode 1, ``(sum_j values[j, 0] W_j, sum_j values[j, 1] W_j)`` with the cubic spline
    W of support H (``sphsolid.kernels``)."""
    out = np.zeros((query.shape[0], 2))
    H2 = H * H
    norm = 8.0 / (math.pi * H * H * H)
    for i in prange(query.shape[0]):
        cx = int((query[i, 0] - lo[0]) // H)
        cy = int((query[i, 1] - lo[1]) // H)
        cz = int((query[i, 2] - lo[2]) // H)
        s0 = 0.0
        s1 = 0.0
        for a in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for b in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for c in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                    cell = (a * dims[1] + b) * dims[2] + c
                    for q in range(start[cell], start[cell + 1]):
                        j = order[q]
                        dx = query[i, 0] - points[j, 0]
                        dy = query[i, 1] - points[j, 1]
                        dz = query[i, 2] - points[j, 2]
                        r2 = dx * dx + dy * dy + dz * dz
                        if r2 >= H2:
                            continue
                        if mode == 0:
                            s0 += 1.0 - r2 / H2
                        else:
                            qq = math.sqrt(r2) / H
                            if qq <= 0.5:
                                wk = norm * (1.0 + qq * qq * (6.0 * qq - 6.0))
                            else:
                                t = 1.0 - qq
                                wk = norm * 2.0 * t * t * t
                            s0 += values[j, 0] * wk
                            s1 += values[j, 1] * wk
        out[i, 0] = s0
        out[i, 1] = s1
    return out


def near(query: np.ndarray, points: np.ndarray, radius: float) -> np.ndarray:
    """Which ``query`` points have one of ``points`` closer than ``radius``."""
    if len(points) == 0 or len(query) == 0:
        return np.zeros(len(query), dtype=bool)
    cells = _cells(points, radius)
    q = np.ascontiguousarray(query, dtype=np.float64)
    return _gather(q, points, np.zeros((len(points), 2)), *cells, radius, 0)[:, 0] > 0.0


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
    lo, dims, start, order = _cells(points, H)
    none = np.zeros((len(points), 2))
    count = _gather(points, points, none, lo, dims, start, order, H, 0)[:, 0]  # self too
    vol = np.asarray(volumes, dtype=np.float64)
    sums = _gather(np.ascontiguousarray(vertices, dtype=np.float64), points,
                   np.stack([vol * count, vol], axis=1), lo, dims, start, order, H, 1)
    num, den = sums[:, 0], sums[:, 1]
    n = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    x = np.clip(n / lattice_count(d, H), 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def wall_contact(vertices: np.ndarray, lower, upper, walled, d: float):
    """``(vertices, contact)``: the vertices within d/4 of a wall face of the container
    (``walled[axis, side]``) moved onto that face, and which they are. Where the fluid
    meets a wall its surface is the wall's plane; marching cubes leaves it within a
    fraction of a spacing of it, with a bump over every particle against the glass. The
    plane is taken ``WALL_GAP`` d inside the face, so that in a render the water's face
    and the glass's inner face do not coincide (coincident surfaces render as speckle)."""
    v = np.array(vertices, dtype=np.float64)
    contact = np.zeros(len(v), dtype=bool)
    for axis in range(3):
        for side, plane in ((0, lower[axis]), (1, upper[axis])):
            if not walled[axis][side]:
                continue
            near = np.abs(v[:, axis] - plane) < 0.25 * d
            v[near, axis] = plane + (WALL_GAP * d if side == 0 else -WALL_GAP * d)
            contact |= near
    return v, contact


def smooth_surface(mesh, points, volumes, H: float, d: float, iterations: int,
                   normal_iterations: int, pinned=None):
    """The surface with its vertices and normals smoothed (module docstring); the
    particles it was made from give the feature weights; ``pinned`` vertices (a boolean
    mask, e.g. :func:`wall_contact`'s) stay where they are."""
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
                            graph, None if pinned is None else ~np.asarray(pinned, bool),
                            max_offset=0.5 * d)
    n = vertex_normals(v, mesh.faces) if iterations > 0 else mesh.normals
    return SurfaceMesh(v, mesh.faces, smooth_normals(n, mesh.faces, normal_iterations, graph))
