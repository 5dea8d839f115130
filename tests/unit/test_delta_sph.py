"""The continuity density with delta-SPH diffusion (physics/density_delta_sph.py).

* Without diffusion, the rate is the time derivative of the summed density (Eq. (5), and
  Eq. (1) for ``density_model = "standard"``), walls and a solid included: central
  differences of the sum along the velocities agree to 1e-6 of the largest rate.
* The diffusion moves density between fluid particles of one rest density only and
  conserves ``sum_i V_i rho_i`` (round-off); it lowers the spread of a noisy density.
* A column at its hydrostatic density is left alone with Fourtakas et al.'s correction
  (its rate is round-off), and not without it (the free surface cuts the kernel).
* A free-surface particle keeps its rest density (the summed one reads 12-15% below).
* The diffusion limits the step to ``h / (6 delta c)``: below the acoustic limit only for
  ``delta > 0.4``.
* A run with it resumes bit for bit (the density is in the checkpoint), and the scene
  keys that conflict with it are refused (exit 3, naming the key).
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

from sphsolid import api
from sphsolid.cli import main
from sphsolid.neighbors import brute_force_neighbors
from sphsolid.physics.density import DENSITY_MODELS, compute_density
from sphsolid.physics.density_delta_sph import continuity_rate
from sphsolid.scene import SceneError

SCENE = """
[simulation]
end_time = 0.04
fps = 50
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]
gravity_ramp = 0.0
density_model = "{model}"

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.16, 0.3]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1e-6

[[materials]]
name = "rubber"
kind = "solid"
density = 2500.0
youngs_modulus = 1e5

[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.2, 0.16, 0.16]

[[bodies]]
name = "block"
material = "rubber"
shape = "box"
lower = [0.06, 0.04, 0.16]
upper = [0.14, 0.12, 0.22]

[physics.pressure]
speed_of_sound = 15.0
negative_pressure = "allow"

[physics.elasticity]

[physics.delta_sph]
"""


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def scene_file(tmp_path, model="number_density", extra=""):
    p = tmp_path / "delta.toml"
    p.write_text(SCENE.format(model=model) + extra)
    return p


def pass_of(sim):
    return next(p for p in sim.passes if p.name == "continuity_density")


def rates(sim, x, v, delta, g=(0.0, 0.0, 0.0)):
    """The continuity pass's rate at positions ``x`` and velocities ``v``."""
    s = sim.state
    p = pass_of(sim)
    start, index = brute_force_neighbors(x, sim.H, s.n_boundary)
    out = np.zeros(s.n)
    c2 = np.full(s.n, p.c * p.c)
    continuity_rate(sim.kernels.gradient, sim.H, p.standard, delta * sim.h,
                    s.n_boundary, x, v, s.mass, s.rest_density, s.density, s.volume, s.kind,
                    c2, np.asarray(g, dtype=float), start, index, out, None)
    return out


def summed(sim, model, x):
    s = sim.state
    start, index = brute_force_neighbors(x, sim.H, s.n_boundary)
    rho = np.zeros(s.n)
    vol = s.volume.copy()
    compute_density(DENSITY_MODELS[model], sim.kernels.value, sim.H, s.n_boundary, x, s.mass,
                    s.rest_density, vol, start, index, rho)
    return rho


@pytest.mark.parametrize("model", ["number_density", "standard"])
def test_the_rate_is_the_derivative_of_the_summed_density(tmp_path, model):
    sim = api.simulation(scene_file(tmp_path, model))
    s = sim.state
    nb = s.n_boundary
    rng = np.random.default_rng(3)
    x = s.x.copy()
    x[nb:] += rng.uniform(-0.15, 0.15, (s.n - nb, 3)) * sim.asm.d  # off the lattice
    v = np.zeros_like(x)
    v[nb:] = rng.normal(0.0, 0.5, (s.n - nb, 3))
    rate = rates(sim, x, v, delta=0.0)
    eps = 1e-6
    fd = (summed(sim, model, x + eps * v) - summed(sim, model, x - eps * v)) / (2 * eps)
    scale = np.abs(rate[nb:]).max()
    assert scale > 0.0
    np.testing.assert_allclose(rate[nb:], fd[nb:], rtol=0, atol=1e-6 * scale)
    # the walls and the solid take part: the particles next to them have rates
    solid = s.kind[nb:] == 1
    assert np.abs(rate[nb:][solid]).max() > 0.01 * scale


def test_the_diffusion_conserves_volume_weighted_density_and_smooths(tmp_path):
    sim = api.simulation(scene_file(tmp_path))
    s = sim.state
    nb = s.n_boundary
    rng = np.random.default_rng(5)
    fluid = np.nonzero(s.kind == 0)[0]
    s.density[fluid] = 1000.0 + rng.normal(0.0, 2.0, len(fluid))
    s.volume[nb:] = s.mass[nb:] / s.density[nb:]
    v = np.zeros_like(s.x)
    rate = rates(sim, s.x, v, delta=0.1)
    # no velocity: the rate is the diffusion's; it moves density, it does not make any
    total = float(np.dot(s.volume[nb:], rate[nb:]))
    assert abs(total) < 1e-12 * float(np.dot(s.volume[nb:], np.abs(rate[nb:])))
    # it lowers the spread: sum V (rho - mean) rate < 0
    dev = s.density[fluid] - s.density[fluid].mean()
    assert float(np.dot(s.volume[fluid] * dev, rate[fluid])) < 0.0
    # the solid's particles neither give nor take (a density jump by design)
    assert np.all(rate[s.kind == 1] == 0.0)


def test_a_hydrostatic_column_is_left_alone_with_the_correction(tmp_path):
    sim = api.simulation(scene_file(tmp_path))
    s = sim.state
    nb = s.n_boundary
    p = pass_of(sim)
    fluid = s.kind == 0
    top = s.x[fluid, 2].max()
    g = np.array([0.0, 0.0, -9.81])
    # rho(z) = rho0 (1 + g (top - z) / c^2): the linear EOS's hydrostatic profile
    s.density[fluid] = 1000.0 * (1.0 + 9.81 * (top - s.x[fluid, 2]) / p.c ** 2)
    s.volume[nb:] = s.mass[nb:] / s.density[nb:]
    v = np.zeros_like(s.x)
    with_correction = rates(sim, s.x, v, delta=0.1, g=g)[fluid]
    without = rates(sim, s.x, v, delta=0.1)[fluid]
    assert np.abs(with_correction).max() < 1e-9
    # without it the kernel cut by the free surface and by the block reads the profile's
    # slope as a density difference to diffuse
    assert np.abs(without).max() > 1e-4


def test_a_free_surface_particle_keeps_its_rest_density(tmp_path):
    sim = api.simulation(scene_file(tmp_path))
    s = sim.state
    fluid = s.kind == 0
    # the water's top layer beside the block (under it is no free surface)
    top = (fluid & (s.x[:, 2] > s.x[fluid, 2].max() - 0.5 * sim.asm.d)
           & ((s.x[:, 0] < 0.05) | (s.x[:, 0] > 0.15)))
    assert top.sum() > 20
    np.testing.assert_allclose(s.density[top], 1000.0, rtol=1e-12)
    sim.t_next_frame = 1.0
    for _ in range(5):
        sim.step()
    # the summed density of the same positions is far below rest at the surface
    summed_top = summed(sim, "number_density", s.x)[top]
    assert summed_top.max() < 0.9 * 1000.0  # measured 850-880 kg/m^3 (cubic, H = 2 d)
    np.testing.assert_allclose(s.density[top], 1000.0, rtol=2e-3)


@pytest.mark.parametrize("delta, binds", [(0.1, False), (1.0, True)])
def test_the_diffusion_limits_the_step_when_strong(tmp_path, delta, binds):
    sim = api.simulation(scene_file(tmp_path, extra=""), [f"physics.delta_sph.coefficient={delta}"])
    p = pass_of(sim)
    (name, value), = p.dt_limits(sim, 0.0, 0.0)
    assert name == "density_diffusion"
    assert value == pytest.approx(sim.h / (6.0 * delta * 15.0), rel=1e-12)
    sim.t_next_frame = 1.0
    sim.step()
    assert (sim.dt_limit == "density_diffusion") == binds, sim.dt_limit


def test_a_run_with_it_resumes_bit_for_bit(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    p = scene_file(tmp_path)
    assert main(["run", str(p), "--out", str(a), "--threads", "1", "--quiet"]) == 0
    assert main(["run", str(p), "--out", str(b), "--threads", "1", "--quiet",
                 "--set", "simulation.end_time=0.02"]) == 0
    assert main(["run", str(p), "--out", str(b), "--threads", "1", "--quiet",
                 "--resume"]) == 0
    fa = list(api.read_frames(a))[-1]
    fb = list(api.read_frames(b))[-1]
    for key in ("x", "v", "density", "pressure"):
        np.testing.assert_array_equal(getattr(fa, key), getattr(fb, key))


@pytest.mark.parametrize("extra, key", [
    ("[physics.transport_velocity]\n", "physics.delta_sph"),
    ("[physics.particle_shifting]\n", "physics.delta_sph"),
])
def test_conflicting_keys_are_refused(tmp_path, extra, key):
    with pytest.raises(SceneError) as exc:
        api.load_scene(scene_file(tmp_path, extra=extra))
    assert exc.value.key == key


def test_it_needs_the_pressure(tmp_path):
    text = SCENE.format(model="number_density").replace(
        '[physics.pressure]\nspeed_of_sound = 15.0\nnegative_pressure = "allow"\n', "")
    p = tmp_path / "nopressure.toml"
    p.write_text(text)
    with pytest.raises(SceneError) as exc:
        api.load_scene(p)
    assert exc.value.key == "physics.delta_sph"
    assert main(["validate", str(p)]) == 3
