"""The implicit pressure, ``physics.pressure.model = "dfsph"`` (physics/pressure_dfsph.py).

* The density rate the solves use is the time derivative of the summed density (Eq. (5),
  and Eq. (1) for ``density_model = "standard"``), walls and a solid included: central
  differences of the sum agree to 1e-6 of the largest rate.
* The pressure force is the rate's adjoint, ``sum_k F_k . u_k = -sum_i P_i S_i R_i(u)``
  (the pressure's work on the volumes, to 1e-10), conserves momentum without walls (to
  round-off), and the Jacobi diagonal ``K_i`` is exactly ``-R_i(a(e_i))``.
* One step meets the tolerance: the density predicted from the velocities the solve
  leaves has a mean compression at most ``density_tolerance``.
* A solve that cannot converge even at ``simulation.time_step.min`` stops the run with
  exit 4, naming the solve, the step, the error and the iterations, and keeps the frames
  written; the keys it cannot honour are refused with exit 3, naming the key.
* The iterations are in the progress line and in every frame of run.json; a run resumes
  bit for bit (the warm starts are in the checkpoint).
"""
from __future__ import annotations

import json

import numba
import numpy as np
import pytest

from sphsolid import api
from sphsolid.cli import main
from sphsolid.kernels import NO_PERIOD
from sphsolid.neighbors import brute_force_neighbors
from sphsolid.physics import pressure_dfsph as dfsph
from sphsolid.physics.density import DENSITY_MODELS, compute_density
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
type = "{container}"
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
model = "dfsph"

[physics.artificial_viscosity]
alpha = 0.05

[physics.elasticity]
"""


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


def scene_file(tmp_path, model="number_density", container="box", extra=""):
    p = tmp_path / "dfsph.toml"
    p.write_text(SCENE.format(model=model, container=container) + extra)
    return p


class Operators:
    """The solve's rate and pressure acceleration at positions ``x`` (brute-force
    neighbours), with the density and volumes summed there."""

    def __init__(self, sim, model, x):
        s = sim.state
        self.sim, self.x, self.nb = sim, x, s.n_boundary
        self.model = DENSITY_MODELS[model]
        self.start, self.index = brute_force_neighbors(x, sim.H, s.n_boundary)
        self.rho = np.zeros(s.n)
        self.vol = s.volume.copy()
        compute_density(self.model, sim.kernels.value, sim.H, s.n_boundary, x, s.mass,
                        s.rest_density, self.vol, self.start, self.index, self.rho)
        self.rho[:s.n_boundary] = s.rest_density[:s.n_boundary]
        m = s.n - s.n_boundary
        self.grad = np.zeros((3, int(self.start[-1])), dtype=dfsph.GRAD_DTYPE)
        self.diag = np.zeros(m)
        self.count = np.zeros(m)
        self.scale = np.zeros(s.n)
        dfsph.pair_gradients(self.model, sim.kernels.gradient, sim.H, s.n_boundary, x,
                             s.mass, s.rest_density, self.rho, self.vol, self.start,
                             self.index, NO_PERIOD, self.grad, self.diag, self.count,
                             self.scale)

    def rate(self, u):
        s = self.sim.state
        out = np.zeros(s.n - s.n_boundary)
        dfsph.density_rate(self.model, s.n_boundary, s.mass, s.rest_density, self.vol, u,
                           self.start, self.index, self.grad, out)
        return out

    def acceleration(self, p):
        s = self.sim.state
        acc = np.zeros((s.n, 3))
        dfsph.pressure_acceleration(self.model, s.n_boundary, s.mass, s.rest_density,
                                    self.vol, self.scale, p, self.start, self.index,
                                    self.grad, acc)
        return acc


def jittered(sim, seed):
    s = sim.state
    nb = s.n_boundary
    rng = np.random.default_rng(seed)
    x = s.x.copy()
    x[nb:] += rng.uniform(-0.15, 0.15, (s.n - nb, 3)) * sim.asm.d  # off the lattice
    return x, rng


@pytest.mark.parametrize("model", ["number_density", "standard"])
def test_the_rate_is_the_derivative_of_the_summed_density(tmp_path, model):
    sim = api.simulation(scene_file(tmp_path, model))
    s = sim.state
    nb = s.n_boundary
    x, rng = jittered(sim, 3)
    v = np.zeros_like(x)
    v[nb:] = rng.normal(0.0, 0.5, (s.n - nb, 3))
    rate = Operators(sim, model, x).rate(v)
    eps = 1e-6
    fd = (Operators(sim, model, x + eps * v).rho - Operators(sim, model, x - eps * v).rho) / (
        2 * eps)
    scale = np.abs(rate).max()
    assert scale > 0.0
    np.testing.assert_allclose(rate, fd[nb:], rtol=0, atol=1e-6 * scale)
    # the walls and the solid take part: the particles next to them have rates
    assert np.abs(rate[s.kind[nb:] == 1]).max() > 0.01 * scale


@pytest.mark.parametrize("model", ["number_density", "standard"])
def test_the_force_is_the_adjoint_of_the_rate_and_the_diagonal_is_exact(tmp_path, model):
    sim = api.simulation(scene_file(tmp_path, model))
    s = sim.state
    nb = s.n_boundary
    x, rng = jittered(sim, 4)
    ops = Operators(sim, model, x)
    p = np.zeros(s.n)
    p[nb:] = rng.uniform(0.0, 2000.0, s.n - nb)
    u = np.zeros_like(x)
    u[nb:] = rng.normal(0.0, 1.0, (s.n - nb, 3))
    power = float(np.sum(s.mass[nb:, None] * ops.acceleration(p)[nb:] * u[nb:]))
    work = -float(np.sum(p[nb:] * ops.scale[nb:] * ops.rate(u)))
    assert power == pytest.approx(work, rel=1e-10)
    # K_i = -R_i(a(e_i)), for particles in the water, at the walls, in and at the solid
    for q in rng.choice(s.n - nb, 25, replace=False):
        e = np.zeros(s.n)
        e[nb + q] = 1.0
        assert -ops.rate(ops.acceleration(e))[q] == pytest.approx(ops.diag[q], rel=1e-6)


def test_the_force_conserves_momentum(tmp_path):
    sim = api.simulation(scene_file(tmp_path, container="none"))
    s = sim.state
    assert s.n_boundary == 0
    x, rng = jittered(sim, 5)
    ops = Operators(sim, "number_density", x)
    p = rng.uniform(0.0, 2000.0, s.n)
    force = s.mass[:, None] * ops.acceleration(p)
    total = np.abs(force.sum(axis=0)).max()
    assert total < 1e-12 * np.abs(force).sum()


def test_a_step_meets_the_tolerance(tmp_path):
    sim = api.simulation(scene_file(tmp_path))
    s = sim.state
    nb = s.n_boundary
    sim.t_next_frame = 1.0
    solve = next(p for p in sim.passes if p.name == "density_solve")
    for _ in range(5):
        sim.step()
    # the step again, stopped before the integration: the velocities the solve leaves,
    # v + dt F / m, predict a density within the tolerance
    for p in sim.passes:
        if p.name == "integrate":
            break
        p.run(sim.ctx)
    v_new = s.v.copy()
    v_new[nb:] += sim.dt * s.force[nb:] / s.mass[nb:, None]
    ops = Operators(sim, "number_density", s.x)
    predicted = ops.rho[nb:] + sim.dt * ops.rate(v_new)
    compression = np.maximum(predicted / s.rest_density[nb:] - 1.0, 0.0).mean()
    tol = sim.scene.physics.pressure.density_tolerance
    assert compression <= tol
    assert solve.errors[-1] <= tol
    # the water bears the weight: the pressure under it is hydrostatic's order
    assert s.pressure[nb:].max() > 0.3 * 1000.0 * 9.81 * 0.16


def test_a_solve_that_cannot_converge_stops_the_run(tmp_path, capsys):
    p = scene_file(tmp_path)
    out = tmp_path / "out"
    code = main(["run", str(p), "--out", str(out), "--threads", "1", "--quiet",
                 "--set", "physics.pressure.max_iterations=2",
                 "--set", "physics.pressure.density_tolerance=1e-7",
                 "--set", "simulation.time_step.min=1e-3"])
    assert code == 4
    err = capsys.readouterr().err
    assert "constant-density solve did not converge at step 1" in err
    assert "after 2 iterations" in err and "mean error" in err and "Traceback" not in err
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "unstable"
    assert rec["failure"]["quantity"] == "density_solve"
    assert len(rec["frames"]) == 1 and (out / "particles").exists()  # frame 0 kept


@pytest.mark.parametrize("extra, key", [
    ('eos = "tait"\n', "physics.pressure.eos"),
    ('multiphase = "same_stiffness"\n', "physics.pressure.multiphase"),
    ('interface = "density_weighted"\n', "physics.pressure.interface"),
    ('negative_pressure = "allow"\n', "physics.pressure.negative_pressure"),
    ("density_tolerance = 0.0\n", "physics.pressure.density_tolerance"),
    ("max_iterations = 1\n", "physics.pressure.max_iterations"),
    ("[physics.delta_sph]\n", "physics.delta_sph"),
    ("[physics.transport_velocity]\n", "physics.transport_velocity"),
])
def test_what_it_cannot_honour_is_refused(tmp_path, extra, key):
    text = SCENE.format(model="number_density", container="box").replace(
        '[physics.pressure]\nmodel = "dfsph"\n', '[physics.pressure]\nmodel = "dfsph"\n'
        + (extra if not extra.startswith("[") else ""))
    if extra.startswith("["):
        text += extra
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(SceneError) as exc:
        api.load_scene(p)
    assert exc.value.key == key
    assert main(["validate", str(p)]) == 3


def test_iterations_are_shown_and_recorded_and_a_run_resumes_bit_for_bit(tmp_path, capsys):
    p = scene_file(tmp_path)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", str(p), "--out", str(a), "--threads", "1"]) == 0
    err = capsys.readouterr().err
    assert "divergence solve" in err and "density solve" in err and "it/step" in err
    frames = json.loads((a / "run.json").read_text())["frames"]
    tol = 1e-4  # the default density_tolerance
    for f in frames[1:]:
        assert f["density_solve_iterations_mean"] >= 1.0
        assert 0.0 <= f["density_solve_error_max"] <= tol
        assert f["divergence_solve_iterations_max"] >= 1
    assert main(["run", str(p), "--out", str(b), "--threads", "1", "--quiet",
                 "--set", "simulation.end_time=0.02"]) == 0
    assert main(["run", str(p), "--out", str(b), "--threads", "1", "--quiet",
                 "--resume"]) == 0
    fa = list(api.read_frames(a))[-1]
    fb = list(api.read_frames(b))[-1]
    for key in ("x", "v", "density", "pressure"):
        np.testing.assert_array_equal(getattr(fa, key), getattr(fb, key))


def test_the_step_is_the_flow_cfl_not_the_acoustic_limit(tmp_path):
    sim = api.simulation(scene_file(tmp_path))
    sim.t_next_frame = 1.0
    for _ in range(3):
        sim.step()
    solve = next(p for p in sim.passes if p.name == "density_solve")
    limits = dict(solve.dt_limits(sim.ctx, 2.0, 0.0))
    assert limits["flow_cfl"] == pytest.approx(0.4 * 0.02 / 2.0)
    every = {name for p in sim.passes for name, _ in p.dt_limits(sim.ctx, 2.0, 9.81)}
    assert "acoustic_cfl" not in every


def test_no_note_names_a_key_it_refuses(tmp_path):
    """The density-ratio notes name WCSPH's keys (``interface``, ``multiphase``), which
    DFSPH refuses: with it they are not given."""
    from sphsolid.advice import scene_notes

    text = SCENE.format(model="number_density", container="box").replace(
        'kind = "solid"\ndensity = 2500.0\nyoungs_modulus = 1e5', "density = 1.0").replace(
        "[physics.elasticity]\n", "")
    p = tmp_path / "air.toml"
    p.write_text(text)
    assert scene_notes(api.load_scene(p)) == []
    wcsph = api.load_scene(p, ['physics.pressure.model="wcsph"'])
    assert any("density_weighted" in n for n in scene_notes(wcsph))
