"""The body force pass (``physics/body_force.py``): it resets each moving
particle's force to its weight m g, leaves wall rows alone, and ramps g as documented."""
from __future__ import annotations

import numpy as np

from sphsolid.physics.body_force import BodyForce, reset_to_weight


def test_reset_to_weight_is_m_g_on_moving_particles_only():
    rng = np.random.default_rng(3)
    n, nb = 500, 120
    mass = rng.uniform(1e-4, 1e-2, n)
    g = np.array([0.3, -1.2, -9.81])
    force = rng.normal(size=(n, 3))  # stale sums from the last step
    walls = force[:nb].copy()
    reset_to_weight(nb, mass, g, force)
    np.testing.assert_array_equal(force[nb:], mass[nb:, None] * g[None, :])  # exact: one product
    np.testing.assert_array_equal(force[:nb], walls)


def test_gravity_ramp_reaches_half_at_half_time_and_full_after():
    g = np.array([0.0, 0.0, -9.81])
    p = BodyForce(g, ramp=0.4)
    np.testing.assert_allclose(p.gravity(0.0), 0.0, atol=1e-15)
    np.testing.assert_allclose(p.gravity(0.2), 0.5 * g, rtol=1e-12)
    # the sinusoidal shape (docs/physics.md (Time step)), not a linear ramp:
    # (1 - cos(pi/4)) / 2 at T/4
    np.testing.assert_allclose(p.gravity(0.1), 0.5 * (1.0 - np.cos(0.25 * np.pi)) * g,
                               rtol=1e-12)
    np.testing.assert_allclose(p.gravity(0.3), 0.5 * (1.0 - np.cos(0.75 * np.pi)) * g,
                               rtol=1e-12)
    np.testing.assert_array_equal(p.gravity(0.4), g)
    np.testing.assert_array_equal(BodyForce(g, ramp=0.0).gravity(0.0), g)
