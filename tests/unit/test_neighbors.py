"""Cell-list neighbour search against the brute-force oracle (exact CSR equality).

Contract (sphsolid/neighbors/__init__.py): for query particles i in [first, n) the
neighbours are ``index[start[i - first]:start[i - first + 1]]``: every j in [0, n) with
``|x_i - x_j| < H`` (strictly), self included, once. The oracle lists them in ascending
index order, the cell list in its stencil order (deterministic, not sorted), so the cell
list's rows are sorted before the comparison.
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from sphsolid.neighbors import CellList, brute_force_neighbors

H = 0.04
LO = np.array([0.0, 0.0, 0.0])
HI = np.array([0.4, 0.32, 0.28])   # not a multiple of H in every axis on purpose: 10 x 8 x 7 cells


def copy_csr(res):
    """CellList.build returns views of reusable buffers: copy before the next build."""
    start, index = res
    return np.array(start, copy=True), np.array(index, copy=True)


def check_contract(x, H, first, start, index):
    """The oracle's own contract, checked directly on a few particles (keeps the oracle honest)."""
    n = len(x)
    assert start.shape == (n - first + 1,)
    assert start[0] == 0 and start[-1] == len(index)
    assert np.all(np.diff(start) >= 1)  # self is always a neighbour
    rng = np.random.default_rng(0)
    for i in rng.choice(np.arange(first, n), size=min(25, n - first), replace=False):
        nb = index[start[i - first]:start[i - first + 1]]
        assert np.all(np.diff(nb) > 0)  # ascending, no duplicates
        assert i in nb
        r2 = np.sum((x - x[i]) ** 2, axis=1)
        np.testing.assert_array_equal(nb, np.nonzero(r2 < H * H)[0])


def sorted_rows(start, index):
    """Each query's neighbours in ascending order (the oracle's order)."""
    out = np.array(index, copy=True)
    for q in range(len(start) - 1):
        out[start[q]:start[q + 1]].sort()
    return out


def assert_same(x, H, first=0, cl=None, reaches=(1, 2, 3)):
    """The cell list's lists (as built by ``cl``, or by fresh grids of every stencil reach)
    hold exactly the oracle's pairs. Returns the last build's (start, index), unsorted."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    bs, bi = brute_force_neighbors(x, H, first)
    check_contract(x, H, first, bs, bi)
    for c in ([cl] if cl is not None else [CellList(LO, HI, H, reach=r) for r in reaches]):
        start, index = copy_csr(c.build(x, first))
        np.testing.assert_array_equal(start, bs)
        np.testing.assert_array_equal(sorted_rows(start, index), bi)
        assert index.dtype == bi.dtype
    return start, index


def uniform_points(n, seed, lo=LO, hi=HI):
    rng = np.random.default_rng(seed)
    return rng.uniform(lo, hi, size=(n, 3))


def clustered_points(seed):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(LO + 2 * H, HI - 2 * H, size=(4, 3))
    pts = [c + rng.normal(scale=s, size=(300, 3)) for c, s in zip(centers, (0.2 * H, 0.5 * H, H, 0.05 * H))]
    pts = np.clip(np.concatenate(pts), LO, HI - 1e-12)
    return pts


def lattice_points(spacing, lo=LO, hi=HI):
    axes = [np.arange(a, b - 1e-12, spacing) for a, b in zip(lo, hi)]
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([a.ravel() for a in g], axis=1)


def test_uniform_random():
    x = uniform_points(3000, 1)
    start, index = assert_same(x, H)
    # sanity: a real neighbourhood, not empty lists
    assert np.mean(np.diff(start)) > 3


def test_uniform_random_dense_and_sparse():
    assert_same(uniform_points(50, 2), H)
    assert_same(uniform_points(6000, 3), H)


def test_clustered():
    x = clustered_points(4)
    start, _ = assert_same(x, H)
    assert np.max(np.diff(start)) > 200  # the tight clusters really are dense


# Binary-exact geometry for the face tests: H and the lattice spacings are powers of two, so
# every coordinate, difference and squared distance below is exact and a pair at distance H
# really is at distance H (with decimal spacings rounding moves such pairs to either side).
HB = 2.0 ** -4                               # 0.0625 m
LOB = np.array([0.0, 0.0, 0.0])
HIB = np.array([8, 6, 5]) * HB               # 8 x 6 x 5 cells of exactly HB


def exact_lattice(spacing):
    k = [np.arange(int(round((b - a) / spacing))) for a, b in zip(LOB, HIB)]
    g = np.meshgrid(*k, indexing="ij")
    return LOB + np.stack([a.ravel() for a in g], axis=1) * spacing


def test_points_on_cell_faces_spacing_H():
    """Lattice of spacing exactly H aligned with lo: every point lies on a cell face, and the
    6 axis neighbours at distance exactly H must be excluded (strict <)."""
    x = exact_lattice(HB)
    cl = CellList(LOB, HIB, HB)
    # cells are made 1e-9 wider than H (the fix for pairs just under H), so the lattice
    # planes sit a hair inside each cell: the strict-< decisions below must still be exact
    assert cl.cell_size * cl.reach > HB
    start, index = assert_same(x, HB, cl=cl)
    # with |x_i - x_j| = H excluded and the next sites at sqrt(2) H, each point sees only itself
    np.testing.assert_array_equal(np.diff(start), 1)
    np.testing.assert_array_equal(index, np.arange(len(x)))
    # the same with full-width cells (a 27-cell stencil)
    assert_same(x, HB, cl=CellList(LOB, HIB, HB, reach=1))
    # and a hair above H every axis neighbour is found
    for reach in (1, 2):
        start2, _ = assert_same(x, HB * (1 + 1e-12),
                                cl=CellList(LOB, HIB, HB * (1 + 1e-12), reach=reach))
        assert np.max(np.diff(start2)) == 7


@pytest.mark.parametrize("reach", [1, 2, 3])
def test_points_on_cell_faces_spacing_half_H(reach):
    x = exact_lattice(0.5 * HB)
    start, index = assert_same(x, HB, cl=CellList(LOB, HIB, HB, reach=reach))
    # interior site: itself, 6 at H/2, 12 at H/sqrt(2), 8 at sqrt(3) H/2 (< H); 2 steps = H excluded
    assert np.max(np.diff(start)) == 27


def test_points_on_cell_faces_decimal_spacing():
    """The same with decimal spacings (H = 0.04 m): pairs near distance H land on either side
    by rounding, and the cell list must decide each exactly as the brute force does."""
    assert_same(lattice_points(H), H)
    assert_same(lattice_points(0.5 * H), H)
    assert_same(lattice_points(0.5 * H) + 1e-17, H)


def test_points_on_cell_faces_shifted_order():
    """Same lattice, shuffled order: the lists still hold exactly the oracle's pairs."""
    x = exact_lattice(0.5 * HB)
    x = x[np.random.default_rng(5).permutation(len(x))]
    for reach in (1, 2):
        assert_same(x, HB, cl=CellList(LOB, HIB, HB, reach=reach))


def test_points_on_upper_faces_and_outside_grid():
    """Points exactly on hi, and points beyond lo/hi (put in the nearest edge cell): clamping
    is monotone and moves no pair of cells further apart, so the search stays exact."""
    k = [np.arange(int(round((b - a) / HB)) + 1) for a, b in zip(LOB, HIB)]   # includes hi
    g = np.meshgrid(*k, indexing="ij")
    x = LOB + np.stack([a.ravel() for a in g], axis=1) * (0.5 * HB)
    x = np.concatenate([x, exact_lattice(0.5 * HB)])
    for reach in (1, 2):
        cl = CellList(LOB, HIB, HB, reach=reach)
        assert_same(x, HB, cl=cl)
        rng = np.random.default_rng(17)
        y = rng.uniform(LOB - 1.5 * HB, HIB + 1.5 * HB, size=(3000, 3))
        assert_same(y, HB, cl=cl)


def test_pair_just_below_H_across_cell_boundary():
    """Two points 0.09999999999999998 m apart (< H = 0.1 m) on a grid whose cells are exactly
    H wide: (x - lo) * inv_cell rounds 0.8999999999999999 * 10.0 up to 9.0, so the points land
    in cells 7 and 9 and the 27-cell stencil misses the pair, which the brute force finds.
    (Package bug, reported: cells exactly H wide leave no room for rounding.) The same holds
    for half-width cells and the 125-cell stencil."""
    Hs = 0.1
    x = np.array([[0.7999999999999999, 0.15, 0.15], [0.8999999999999999, 0.15, 0.15]])
    assert np.sum((x[0] - x[1]) ** 2) < Hs * Hs
    for reach in (1, 2):
        assert_same(x, Hs, cl=CellList([0.0, 0.0, 0.0], [1.0, 0.3, 0.3], Hs, reach=reach))


def test_coincident_points():
    rng = np.random.default_rng(6)
    base = uniform_points(40, 7)
    x = base[rng.integers(0, len(base), size=1200)]   # ~30 copies of each point
    x = np.concatenate([x, np.repeat(x[:1], 200, axis=0)])  # and one heavily stacked point
    start, _ = assert_same(x, H)
    assert np.max(np.diff(start)) > 200


def test_first_greater_than_zero():
    """Walls first: queries only for i >= first, but walls are still found as neighbours."""
    walls = lattice_points(0.5 * H, LO, np.array([0.4, 0.32, 0.04]))
    fluid = uniform_points(1500, 8, np.array([0.0, 0.0, 0.01]), HI)
    x = np.concatenate([walls, fluid])
    first = len(walls)
    start, index = assert_same(x, H, first)
    assert len(start) == len(fluid) + 1
    assert np.any(index < first)  # some fluid particles see walls
    # first == n - 1 and first == n (no queries at all)
    assert_same(x, H, len(x) - 1)
    s, i = copy_csr(CellList(LO, HI, H).build(np.ascontiguousarray(x), len(x)))
    np.testing.assert_array_equal(s, [0])
    assert len(i) == 0


def test_around():
    x = clustered_points(9) * 3.0 - 0.5   # points well outside [LO, HI], some negative
    cl = CellList.around(x, H)
    assert np.all(cl.lo <= x.min(axis=0))
    assert cl.cell_size * cl.reach >= H
    assert_same(x, H, cl=cl)
    assert_same(x, H, first=100, cl=cl)


def test_around_non_cubic_extent():
    """A flat, elongated cloud: per-axis cell counts differ widely."""
    rng = np.random.default_rng(10)
    x = rng.uniform([0, 0, 0], [1.0, 0.13, 0.05], size=(2500, 3))
    cl = CellList.around(x, H)
    assert cl.cell_size * cl.reach >= H
    assert_same(x, H, cl=cl)


def test_rebuild_reuses_buffers():
    cl = CellList(LO, HI, H)
    a = uniform_points(2000, 11)
    b = clustered_points(12)              # different n and a much longer index array
    c = uniform_points(2000, 13)          # same n as a: the buffers are kept, not reallocated
    d = a[:500]                           # fewer particles: stale tail must not leak in
    ra = assert_same(a, H, cl=cl)
    assert_same(b, H, cl=cl)
    assert_same(c, H, cl=cl)
    assert_same(d, H, cl=cl)
    ra2 = assert_same(a, H, cl=cl)
    np.testing.assert_array_equal(ra[0], ra2[0])
    np.testing.assert_array_equal(ra[1], ra2[1])
    # moving the same particles and rebuilding (the simulation's use)
    moved = a + np.random.default_rng(14).normal(scale=0.1 * H, size=a.shape)
    moved = np.clip(moved, LO, HI - 1e-12)
    assert_same(moved, H, cl=cl)
    # first changes between builds on the same object
    assert_same(moved, H, first=300, cl=cl)
    assert_same(moved, H, first=0, cl=cl)


@pytest.fixture
def restore_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def _thread_comparison():
    x = np.ascontiguousarray(np.concatenate([uniform_points(3000, 15), clustered_points(16)]))
    results = []
    for nt in (1, 2, 1):
        numba.set_num_threads(nt)
        assert numba.get_num_threads() == nt
        results.append(copy_csr(CellList(LO, HI, H).build(x, 50)))
    for s, i in results[1:]:
        np.testing.assert_array_equal(s, results[0][0])
        np.testing.assert_array_equal(i, results[0][1])
    bs, bi = brute_force_neighbors(x, H, 50)
    np.testing.assert_array_equal(results[0][0], bs)
    np.testing.assert_array_equal(sorted_rows(*results[0]), bi)
    # with a Verlet skin: the filtered superset, also the same for 1 and 2 threads
    moved = x + np.random.default_rng(3).normal(scale=0.02 * H, size=x.shape)
    skinned = []
    for nt in (1, 2):
        numba.set_num_threads(nt)
        cl = CellList(LO, HI, H, skin=0.2 * H)
        cl.build(x, 50)
        skinned.append(copy_csr(cl.build(moved, 50)))
        assert cl.searches == 1
    bs, bi = brute_force_neighbors(moved, H, 50)
    for s, i in skinned:
        np.testing.assert_array_equal(s, bs)
        np.testing.assert_array_equal(i, skinned[0][1])  # same order for 1 and 2 threads
        np.testing.assert_array_equal(sorted_rows(s, i), bi)


def test_thread_count_independent(restore_threads):
    if numba.config.NUMBA_NUM_THREADS >= 2:
        _thread_comparison()
        return
    # a one-core machine: numba caps threads at NUMBA_NUM_THREADS (the core count), so run
    # the same comparison in a child process that is allowed 2 threads
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_NUM_THREADS="2")
    code = ("import sys; sys.path.insert(0, %r); import test_neighbors as t; "
            "t._thread_comparison()" % os.path.dirname(__file__))
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("skin", [0.1 * H, 0.25 * H, 1.0 * H])
def test_verlet_skin_gives_the_exact_lists_along_a_trajectory(skin):
    """With a skin (and no patching) the lists still equal the oracle's at every step of a
    random walk (steps of 0.02 H, some particles jumping 0.6 skin at once), the cell search
    runs only when some particle has moved skin / 2 since the last one, and a change of n or of
    ``first`` (an emitter, a resumed run) forces a search."""
    rng = np.random.default_rng(21)
    x = np.concatenate([uniform_points(1500, 22), clustered_points(23)])
    cl = CellList(LO, HI, H, skin=skin, patch_fraction=0.0)  # no patches: see below
    x0 = x.copy()
    searches = []
    for step in range(40):
        assert_same(x, H, first=100, cl=cl)
        searches.append(cl.searches)
        if cl.searches != (searches[-2] if step else 0):
            x0 = x.copy()  # a search just ran: displacements count from here
        # the search ran iff the largest displacement since the previous search reached skin/2
        x = x + rng.normal(scale=0.02 * H, size=x.shape)
        if step % 7 == 3:
            x[rng.integers(0, len(x), 5)] += 0.6 * skin
        x = np.clip(x, LO, HI - 1e-12)
        moved = np.sqrt(np.max(np.sum((x - x0) ** 2, axis=1)))
        before = cl.searches
        assert_same(x, H, first=100, cl=cl)
        assert (cl.searches > before) == (moved > 0.5 * skin)
        if cl.searches > before:
            x0 = x.copy()
    assert 1 < cl.searches < 80  # it did reuse the superset, and it did refresh it
    n = cl.searches
    assert_same(x[:-10], H, first=100, cl=cl)   # fewer particles
    assert cl.searches == n + 1
    assert_same(x[:-10], H, first=50, cl=cl)    # another first
    assert cl.searches == n + 2



@pytest.mark.parametrize("skin", [0.1 * H, 0.25 * H])
def test_fast_particles_are_patched_with_the_exact_lists(skin):
    """A slow drift (0.004 H per axis per step) while a few particles, queries and
    non-queries, jump 0.6 skin: the lists equal the oracle's at every step; a build patches
    (no cell search) while at most patch_fraction of the particles have moved skin / 2 since
    the superset, and searches once more have."""
    rng = np.random.default_rng(31)
    x = np.concatenate([uniform_points(1500, 32), clustered_points(33)])
    first = 100
    m = len(x) - first
    cl = CellList(LO, HI, H, skin=skin, patch_fraction=0.02)
    assert_same(x, H, first=first, cl=cl)
    x0 = x.copy()
    patched = searched = 0
    for step in range(60):
        x = x + rng.normal(scale=0.004 * H, size=x.shape)
        jump = rng.integers(0, len(x), 4)
        jump[0] = rng.integers(0, first)  # a non-query particle moves fast too
        x[jump] += rng.normal(size=(4, 3)) * 0.6 * skin
        x = np.clip(x, LO, HI - 1e-12)
        fast = int(np.sum(np.sum((x - x0) ** 2, axis=1) > (0.5 * skin) ** 2))
        s0, p0 = cl.searches, cl.patches
        assert_same(x, H, first=first, cl=cl)
        if fast > 0.02 * m:
            assert cl.searches == s0 + 1 and cl.patches == p0
            x0 = x.copy()
            searched += 1
        elif fast:
            assert cl.searches == s0 and cl.patches == p0 + 1
            patched += 1
        else:
            assert cl.searches == s0 and cl.patches == p0
    assert patched >= 10 and searched >= 2  # both paths ran, many times


def test_a_fast_cluster_is_patched_with_the_exact_lists(restore_threads):
    """A splash: every particle within 3 H of a point moves 0.7 skin at once (so most of its
    pairs are between fast particles, which the patch finds through its own cell chains,
    ``_bin_fast``), two of them into the far corners of the grid, beside a few random
    jumps. The patched lists equal the oracle's, at 1 and 2 threads alike (in order too),
    and a second patch from the same superset (the chains reset after the first) too."""
    rng = np.random.default_rng(51)
    x = np.concatenate([uniform_points(2500, 52), clustered_points(53)])
    first = 100
    skin = 0.25 * H
    centre = np.array([0.2, 0.16, 0.14])
    splash = np.flatnonzero(np.sum((x - centre) ** 2, axis=1) < (3 * H) ** 2)
    assert len(splash) > 60
    moved = x.copy()
    moved[splash] += 0.7 * skin * np.array([0.6, 0.0, 0.8])
    moved[splash[:2]] = [LO + 1e-9, HI - 1e-9]
    moved[rng.integers(0, len(x), 10)] += 0.6 * skin
    moved = np.clip(moved, LO, HI - 1e-12)
    again = np.clip(moved + rng.normal(scale=0.01 * H, size=x.shape), LO, HI - 1e-12)
    out = []
    for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(threads)
        cl = CellList(LO, HI, H, skin=skin, patch_fraction=0.5)
        assert_same(x, H, first=first, cl=cl)
        out.append(assert_same(moved, H, first=first, cl=cl))
        assert_same(again, H, first=first, cl=cl)
        assert cl.searches == 1 and cl.patches == 2
        assert np.all(cl._fhead == -1)
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_patched_lists_are_the_same_for_1_and_2_threads(restore_threads):
    """The patch's own order (fast neighbours appended in index order, a serial transpose)
    does not depend on the thread count either."""
    rng = np.random.default_rng(41)
    x = np.concatenate([uniform_points(1500, 42), clustered_points(43)])
    moved = x.copy()
    moved[rng.integers(0, len(x), 20)] += 0.3 * H
    moved = np.clip(moved, LO, HI - 1e-12)
    out = []
    for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(threads)
        cl = CellList(LO, HI, H, skin=0.25 * H)
        cl.build(x, 50)
        out.append(copy_csr(cl.build(moved, 50)))
        assert cl.patches == 1 and cl.searches == 1
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_invalidated_superset_gives_the_lists_of_a_fresh_grid():
    """The resume guarantee (the simulation invalidates at every frame start, where a
    resumed run starts): after ``invalidate`` the lists, order included, are those of a new
    grid that first sees the same positions, however the old superset came about."""
    rng = np.random.default_rng(31)
    x0 = np.concatenate([uniform_points(1500, 32), clustered_points(33)])
    walk = [x0]
    for _ in range(3):  # steps of 0.004 H per axis: at most ~0.02 H each, well inside skin/2
        walk.append(np.clip(walk[-1] + rng.normal(scale=0.004 * H, size=x0.shape), LO, HI - 1e-12))
    walk = walk[1:]
    run = CellList(LO, HI, H, skin=0.25 * H)
    run.build(x0, 100)
    run.build(walk[0], 100)        # filtered from the superset of x0
    run.invalidate()
    run.build(walk[1], 100)        # a frame start: the superset is searched at walk[1]
    n = run.searches
    a = copy_csr(run.build(walk[2], 100))
    assert run.searches == n       # walk[2] is within skin/2 of walk[1]: filtered
    resumed = CellList(LO, HI, H, skin=0.25 * H)
    resumed.build(walk[1], 100)
    b = copy_csr(resumed.build(walk[2], 100))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    bs, bi = brute_force_neighbors(walk[2], H, 100)
    np.testing.assert_array_equal(sorted_rows(*a), bi)


# --------------------------------------------------------------------------- rows per thread
def test_row_blocks_split_rows_into_runs_of_near_equal_pairs():
    """Blocks are consecutive, cover every row once, and each holds its share of the
    entries to within one row's length (the boundary nearest to each share)."""
    from sphsolid.neighbors.cell_list import row_blocks
    rng = np.random.default_rng(3)
    lengths = rng.integers(0, 60, 5000)
    lengths[:2500] *= 2  # a dense first half, as the pool below a jet
    start = np.concatenate([[0], np.cumsum(lengths)])
    for nb in (1, 2, 3, 8, 64):
        b = row_blocks(start, nb)
        assert b.shape == (nb + 1,) and b[0] == 0 and b[-1] == len(lengths)
        assert np.all(np.diff(b) >= 0)
        share = start[-1] / nb
        per = np.diff(start[b])
        assert np.abs(per - share).max() <= lengths.max()
    rows_equal = np.diff(start[[0, 2500, 5000]])  # prange's split: 2:1 here
    assert rows_equal[0] > 1.8 * rows_equal[1]
    assert np.abs(np.diff(start[row_blocks(start, 2)]) - start[-1] / 2).max() <= lengths.max()
    # degenerate lists: no rows, rows without pairs
    np.testing.assert_array_equal(row_blocks(np.zeros(1, np.int64), 4), [0, 0, 0, 0, 0])
    np.testing.assert_array_equal(row_blocks(np.zeros(4, np.int64), 2)[[0, -1]], [0, 3])


def test_pair_loops_give_the_same_bits_for_any_row_blocks():
    """Density, the fused pressure + artificial viscosity and the superset filter run
    ``prange`` over blocks of rows; each row is still summed by one thread in its own
    order, so the results must be identical bit for bit for every split."""
    from sphsolid.kernels import CUBIC
    from sphsolid.neighbors.cell_list import _filter, row_blocks
    from sphsolid.physics.density import NUMBER_DENSITY, STANDARD, compute_density
    from sphsolid.physics.pressure_av_fused import pressure_and_viscosity_force
    rng = np.random.default_rng(11)
    n, nb, h = 900, 150, 0.1
    x = rng.uniform(0.0, 1.0, (n, 3))
    x[nb:nb + 300] *= 0.4  # a dense clump: rows of very unequal length
    v = rng.normal(0.0, 1.0, (n, 3))
    mass = rng.uniform(0.5, 2.0, n)
    rest = rng.choice([1000.0, 5000.0], n)
    start, index = brute_force_neighbors(x, h, nb)
    splits = [row_blocks(start, k) for k in (1, 2, 5, 16)]
    splits.append(np.array([0, 10, 10, 600, n - nb]))  # uneven, with an empty block
    for model in (NUMBER_DENSITY, STANDARD):
        out = []
        for b in splits:
            rho = np.zeros(n)
            vol = np.full(n, 1e-3)
            compute_density(model, CUBIC, h, nb, x, mass, rest, vol, start, index, rho, b)
            out.append((rho, vol))
        for rho, vol in out[1:]:
            assert np.array_equal(rho, out[0][0]) and np.array_equal(vol, out[0][1])
        assert np.all(out[0][0][nb:] > 0.0)
    rho = rng.uniform(900.0, 1100.0, n)
    vol = mass / rho
    p = rng.normal(0.0, 1e4, n)
    forces = []
    for b in splits:
        f = np.zeros((n, 3))
        pressure_and_viscosity_force(CUBIC, h, 0.3, 20.0, nb, x, v, mass, rho, rest, vol, p,
                                     start, index, f, b)
        forces.append(f)
    assert np.abs(forces[0]).max() > 0.0
    for f in forces[1:]:
        assert np.array_equal(f, forces[0])
    # the filter: the superset of radius 1.5 h filtered to h, rows kept in place
    sstart, sindex = brute_force_neighbors(x, 1.5 * h, nb)
    kept = []
    for k in (1, 2, 7):
        counts = np.zeros(n - nb, np.int64)
        rows = np.zeros(sindex.shape[0], np.int32)
        _filter(x, nb, h * h, sstart, sindex.astype(np.int32), row_blocks(sstart, k), counts,
                rows)
        kept.append(np.concatenate([rows[sstart[q]:sstart[q] + counts[q]]
                                    for q in range(n - nb)]))
        np.testing.assert_array_equal(counts, np.diff(start))
    for r in kept[1:]:
        np.testing.assert_array_equal(r, kept[0])
    np.testing.assert_array_equal(kept[0], index)
