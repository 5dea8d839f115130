"""Feature-weighted smoothing of fluid surfaces (sphsolid/surface/smoothing.py): it keeps
every piece's volume (a drop, a sheet, a ball), leaves thin features nearly alone,
flattens a rough pool top, keeps pinned vertices, gives unit outward normals and does not
depend on the thread count.

Tolerances, set before the runs: volumes within 0.2% of the unsmoothed surface's (the
restoration is second order in the offset); a lone drop's weights below 0.05; the rough
top's RMS tilt at least halved by the default 25 iterations.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from sphsolid.surface.field import SurfaceMesh, iso_surface, vertex_normals
from sphsolid.surface.measure import components, normal_tilt, volume
from sphsolid.surface.smoothing import (feature_weights, lattice_count, restore_volumes,
                                        smooth_surface, vertex_graph, wall_contact)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "cli"))
from test_mesh import sph_volumes as mesh_sph_volumes  # noqa: E402

D = 0.01
H = 2 * D


def sph_volumes(x):
    return mesh_sph_volumes(x, H)


def lattice(nx, ny, nz):
    g = [(np.arange(n) + 0.5) * D for n in (nx, ny, nz)]
    return np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)


def smoothed(x, vol=None, **kw):
    vol = sph_volumes(x) if vol is None else vol
    raw = iso_surface(x, vol, H, 0.35 * D)
    return raw, smooth_surface(raw, x, vol, H, D, kw.get("iterations", 25),
                               kw.get("normal_iterations", 10), kw.get("pinned"))


@pytest.fixture(autouse=True)
def keep_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_lattice_count_is_the_bulk_particle_count():
    x = lattice(9, 9, 9)
    centre = np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1))
    r2 = np.sum((x - x[centre]) ** 2, axis=1) / H ** 2
    assert np.isclose(np.sum(np.clip(1 - r2, 0, None)), lattice_count(D, H))
    assert lattice_count(D, H) == pytest.approx(13.5)


@pytest.mark.parametrize("shape", ["drop", "pair", "sheet", "ball"])
def test_every_piece_keeps_its_volume(shape):
    g = np.arange(-8, 9) * D
    if shape == "drop":
        x = np.zeros((1, 3))
    elif shape == "pair":
        x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 3.5 * D]])  # two separate drops
    elif shape == "sheet":
        x = lattice(16, 16, 2)
    else:
        b = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        x = b[np.linalg.norm(b, axis=1) <= 6 * D]
    raw, smooth = smoothed(x)
    assert components(smooth.faces, len(smooth.vertices)) == components(raw.faces,
                                                                        len(raw.vertices))
    v0, v1 = volume(raw.vertices, raw.faces), volume(smooth.vertices, smooth.faces)
    assert abs(v1 / v0 - 1) < 2e-3, (shape, v1 / v0)


def test_a_lone_drop_is_left_nearly_alone():
    x = np.zeros((1, 3))
    vol = sph_volumes(x)
    raw = iso_surface(x, vol, H, 0.35 * D)
    w = feature_weights(raw.vertices, x, vol, H, D)
    assert w.max() < 0.05
    _, smooth = smoothed(x)
    assert np.abs(smooth.vertices - raw.vertices).max() < 0.02 * D


def test_a_rough_pool_top_is_flattened_and_pinned_vertices_stay():
    """A block whose top layer is jittered in height by up to 0.3 d: the smoothed top
    tilts at most half as much; vertices marked as wall contact do not move."""
    rng = np.random.default_rng(7)
    x = lattice(14, 14, 5)
    top = x[:, 2] > 4 * D
    x[top, 2] += rng.uniform(-0.3, 0.3, top.sum()) * D
    vol = sph_volumes(x)
    raw = iso_surface(x, vol, H, 0.35 * D)

    def top_faces(m):
        a, b, c = (m.vertices[m.faces[:, i]] for i in range(3))
        cen = (a + b + c) / 3
        inner = np.all((cen[:, :2] > 3 * D) & (cen[:, :2] < 11 * D), axis=1)
        return inner & (cen[:, 2] > 4 * D)

    snapped, pinned = wall_contact(raw.vertices, (0, 0, 0), (1, 1, 1),
                                   np.array([[False, False], [False, False], [True, False]]), D)
    assert pinned.sum() > 100  # the block's bottom, now on the floor's plane
    assert np.all(snapped[pinned, 2] == 0.01 * D) and np.array_equal(snapped[~pinned],
                                                               raw.vertices[~pinned])
    raw = SurfaceMesh(snapped, raw.faces, raw.normals)
    smooth = smooth_surface(raw, x, vol, H, D, 25, 10, pinned)
    before = normal_tilt(raw.vertices, raw.faces, select=top_faces(raw))[0]
    after = normal_tilt(smooth.vertices, smooth.faces, select=top_faces(smooth))[0]
    assert after < 0.5 * before, (before, after)
    assert np.array_equal(smooth.vertices[pinned], raw.vertices[pinned])


def test_normals_are_unit_and_outward():
    x = lattice(8, 8, 8)
    _, smooth = smoothed(x)
    assert np.allclose(np.linalg.norm(smooth.normals, axis=1), 1.0)
    geometric = vertex_normals(smooth.vertices, smooth.faces)
    assert np.min(np.sum(geometric * smooth.normals, axis=1)) > 0.5


def test_smoothing_does_not_depend_on_the_thread_count():
    rng = np.random.default_rng(3)
    x = lattice(10, 10, 4) + rng.uniform(-0.2, 0.2, (400, 3)) * D
    out = []
    for threads in (1, min(3, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(threads)
        out.append(smoothed(x)[1])
    assert np.array_equal(out[0].vertices, out[1].vertices)
    assert np.array_equal(out[0].normals, out[1].normals)


def test_the_gather_uses_the_cubic_spline_and_the_neighbour_count():
    """The weights' two sums: ``sum (1 - r^2/H^2)`` and the cubic spline of
    ``sphsolid.kernels`` (written out in the gather), at distances across the support."""
    from sphsolid.kernels import CUBIC, w
    from sphsolid.surface.smoothing import _cells, _gather

    p = np.zeros((1, 3))
    r = np.linspace(0.0, 1.2 * H, 25)
    q = np.stack([r, np.zeros_like(r), np.zeros_like(r)], axis=1)
    cells = _cells(p, H)
    got = _gather(q, p, np.array([[2.0, 1.0]]), *cells, H, 1)
    want = np.array([w(CUBIC, float(x), H) for x in r])
    assert np.allclose(got[:, 1], want, rtol=1e-12, atol=0) and np.allclose(got[:, 0], 2 * want)
    count = _gather(q, p, np.zeros((1, 2)), *cells, H, 0)[:, 0]
    assert np.allclose(count, np.clip(1 - (r / H) ** 2, 0, None))


def test_a_piece_that_cannot_take_its_volume_back_is_not_torn_apart():
    """A ball whose vertices are all pinned but three, and whose smoothed copy lost 30% of
    its volume: with ``max_offset`` the three move by at most that per round, where the
    unbounded restoration would throw them many spacings out."""
    g = np.arange(-8, 9) * D
    b = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x = b[np.linalg.norm(b, axis=1) <= 4 * D]
    raw = iso_surface(x, sph_volumes(x), H, 0.35 * D)
    centre = raw.vertices.mean(axis=0)
    shrunk = centre + 0.9 * (raw.vertices - centre)  # 0.9^3: 27% less volume
    graph = vertex_graph(raw.faces, len(raw.vertices))
    movable = np.zeros(len(raw.vertices), bool)
    movable[:3] = True
    free = restore_volumes(raw.vertices, shrunk, raw.faces, graph, movable)
    bounded = restore_volumes(raw.vertices, shrunk, raw.faces, graph, movable,
                              max_offset=0.5 * D)
    assert np.abs(free - shrunk).max() > 5 * D  # the failure the bound prevents
    assert np.abs(bounded - shrunk).max() <= 2 * 0.5 * D + 1e-12  # two rounds
    assert np.array_equal(bounded[~movable], shrunk[~movable])
