"""A periodic open channel (scenes/open_channel.toml): a viscous layer flowing down a tilted
floor, endless in x and y through its periodic faces, against the steady half-Poiseuille
profile ``u(z) = (g_x / nu) (h z - z^2 / 2)`` (docs/validation.md (Open channel)).

The floor's no-slip condition acts about one particle spacing below its face (the wall
particles' viscous term sees a sheared layer over the first spacing): a slip length
delta ~ d raises the mean velocity by about 2 delta / h, so the tolerances scale with d / h
and the error falls at first order with d."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sphsolid import api

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "open_channel.toml"


def steady_mean(sets=()):
    """(measured, analytic) mean velocity along x [m/s] at the scene's end, and the
    profile's layer means from the floor up."""
    sim = api.simulation(SCENE, list(sets))
    sc = sim.scene
    h = sc.bodies[0].upper[2] - sc.bodies[0].lower[2]
    gx, nu = sc.simulation.gravity[0], sc.materials[0].kinematic_viscosity
    sim.advance_to(sc.simulation.end_time)
    s = sim.state
    x, u = s.x[s.moving], s.v[s.moving, 0]
    d = sc.simulation.particle_spacing
    layers = [float(u[np.abs(x[:, 2] - (k + 0.5) * d) < 0.25 * d].mean())
              for k in range(int(round(h / d)))]
    return float(u.mean()), gx * h * h / (3.0 * nu), layers, s


def test_open_channel_settles_to_half_poiseuille():
    """h = 10 d: the mean within 20% of g_x h^2 / (3 nu) and above it (the wall slips by
    about d); the profile rises from the floor to the surface; the layer stays in the
    period and keeps its depth."""
    u, ref, layers, s = steady_mean()
    err = u / ref - 1.0
    print(f"mean {u:.5f} m/s, analytic {ref:.5f} m/s, error {err:+.3f}")
    assert 0.0 < err < 0.20
    assert np.all(np.diff(layers) > 0.0)
    x = s.x[s.moving]
    assert np.all((x[:, 0] >= 0.0) & (x[:, 0] <= 0.04) & (x[:, 1] >= 0.0) & (x[:, 1] <= 0.04))
    # the free surface stays where it was (the layer is compressed by its weight only):
    # the top particles within d / 2 of their start at h - d / 2
    assert abs(float(x[:, 2].max()) - 0.0475) < 0.0025


def test_open_channel_other_depth_and_viscosity():
    """Another case, not the one the tolerance above was first seen on: h = 8 d, nu twice
    and g_x twice as large (the same analytic mean at h = 0.04 m: 0.0267 m/s). Within 25%
    (2 delta / h with delta <= d) and above the analytic mean."""
    u, ref, _, _ = steady_mean(["bodies[0].upper=[0.04, 0.04, 0.04]",
                                "materials[0].kinematic_viscosity=0.02",
                                "simulation.gravity=[1.0, 0.0, -9.81]",
                                "simulation.end_time=0.6"])
    err = u / ref - 1.0
    print(f"mean {u:.5f} m/s, analytic {ref:.5f} m/s, error {err:+.3f}")
    assert 0.0 < err < 0.25


@pytest.mark.slow
def test_open_channel_converges_at_first_order():
    """Halving d (h = 20 d) at least nearly halves the error: at most 0.6 times the
    error at h = 10 d."""
    coarse, ref, _, _ = steady_mean()
    fine, _, _, _ = steady_mean(["simulation.particle_spacing=0.0025"])
    e1, e2 = coarse / ref - 1.0, fine / ref - 1.0
    print(f"error at h = 10 d {e1:+.4f}, at 20 d {e2:+.4f}, ratio {e2 / e1:.3f}")
    assert 0.0 < e2 < 0.6 * e1
