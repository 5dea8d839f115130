"""benchmarks/cluster_pairs.py: the cluster-pair density computes the shipped number
density, walls included (so its time is that of the same work)."""
from __future__ import annotations

import numpy as np

from _bench import bench_modules
from sphsolid.kernels import CUBIC
from sphsolid.neighbors import CellList
from sphsolid.physics.density import NUMBER_DENSITY, compute_density


def test_cluster_pairs_give_the_shipped_density():
    (CP,) = bench_modules("cluster_pairs")
    rng = np.random.default_rng(5)
    H, nb, n = 0.05, 150, 901  # 751 moving: the last cluster of some cells is padded
    x = rng.uniform(0.0, 0.4, size=(n, 3))
    mass = rng.uniform(0.5, 2.0, n)
    rest = rng.uniform(900.0, 1100.0, n)
    vol = rng.uniform(0.5e-6, 1.5e-6, n)
    start, index = CellList(np.zeros(3), np.full(3, 0.4), H).build(x, nb)
    rho = np.empty(n)
    compute_density(NUMBER_DENSITY, CUBIC, H, nb, x, mass, rest, vol.copy(), start.copy(),
                    index.copy(), rho)
    cl = CP.Clusters(x, nb, mass, rest, vol, H)
    for threads in (1, 2):
        got = cl.scatter(CP.run_clusters(cl, CUBIC, H, H, threads), n)
        assert not np.isnan(got[nb:]).any()
        np.testing.assert_allclose(got[nb:], rho[nb:], rtol=1e-13)
