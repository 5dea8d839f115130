"""The Taylor-Green vortex (benchmarks/taylor_green.py): a periodic box, Re = 100, the
kinetic energy's decay rate against the analytic 4 nu k^2 (docs/validation.md
(Taylor–Green vortex)). The transport-velocity formulation with H = 3 d: within 5%, at
d = L/40 (the issue's case) and at d = L/32 with Re = 80 (another resolution and
viscosity). Slow: about a minute each."""
from __future__ import annotations

import numba
import pytest

from _bench import bench_modules

(tg,) = bench_modules("taylor_green")

pytestmark = pytest.mark.slow


@pytest.fixture(autouse=True)
def two_threads():
    n = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    yield
    numba.set_num_threads(n)


def test_taylor_green_decay_rate_with_the_transport_velocity():
    r = tg.simulate(per_L=40, support_ratio=3.0, negative="allow", transport=True,
                    end_time=1.0)
    print(f"rate {r['rate']:.4f} 1/s, analytic {r['analytic_rate']:.4f}, "
          f"ratio {r['rate_ratio']:.4f}")
    assert abs(r["rate_ratio"] - 1.0) < 0.05


def test_taylor_green_other_resolution_and_viscosity():
    r = tg.simulate(per_L=32, support_ratio=3.0, negative="allow", transport=True,
                    end_time=0.8, nu=0.0125)
    print(f"rate {r['rate']:.4f} 1/s, analytic {r['analytic_rate']:.4f}, "
          f"ratio {r['rate_ratio']:.4f}")
    assert abs(r["rate_ratio"] - 1.0) < 0.05
