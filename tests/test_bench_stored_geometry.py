"""benchmarks/stored_geometry.py: the stored-geometry variant computes the shipped density
and pressure + artificial viscosity forces (so its time is that of the same work)."""
from __future__ import annotations

import numpy as np

from _bench import bench_modules
from sphsolid.kernels import CUBIC
from sphsolid.neighbors import CellList
from sphsolid.neighbors.cell_list import row_blocks
from sphsolid.physics.density import NUMBER_DENSITY, STANDARD


def test_stored_geometry_gives_the_shipped_density_and_forces():
    (SG,) = bench_modules("stored_geometry")
    rng = np.random.default_rng(3)
    H, nb, n = 0.05, 150, 900
    x = rng.uniform(0.0, 0.4, size=(n, 3))
    v = rng.normal(0.0, 1.0, size=(n, 3))
    mass = rng.uniform(0.5, 2.0, n)
    rest = rng.uniform(900.0, 1100.0, n)
    vol = rng.uniform(0.5e-6, 1.5e-6, n)
    pressure = rng.uniform(-100.0, 1000.0, n)
    start, index = CellList(np.zeros(3), np.full(3, 0.4), H).build(x, nb)
    start, index = start.copy(), index.copy()
    for model in (NUMBER_DENSITY, STANDARD):
        shipped, stored = SG.variants(model, CUBIC, CUBIC, H, 0.05, 20.0, nb, x, v, mass,
                                      rest, vol, pressure, start, index, row_blocks(start))
        rho_a, f_a = (a.copy() for a in shipped())
        rho_b, f_b = stored()
        assert np.abs(f_a[nb:]).max() > 0.0
        np.testing.assert_allclose(rho_b[nb:], rho_a[nb:], rtol=1e-13)
        assert np.abs(f_b - f_a)[nb:].max() <= 1e-12 * np.abs(f_a[nb:]).max()
