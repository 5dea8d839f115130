"""A step is a tuple of small named passes, built once from the scene by :func:`build_passes`.

An effect the scene does not name produces no pass: the stepper never looks at the scene
again and never branches on what is enabled. Order (physics.md §4.4): neighbours,
density, EOS, forces (body force first, it resets the accumulator), time step, integrate.
Each pass is timed under its name by the simulation.
"""
from __future__ import annotations

import math

import numpy as np

from .physics.artificial_viscosity_monaghan1992 import artificial_viscosity_force
from .physics.body_force import reset_to_weight
from .physics.density import DENSITY_MODELS, compute_density
from .physics.integrator import integrate, speeds
from .physics.pressure_av_fused import pressure_and_viscosity_force
from .physics.pressure_wcsph import (EOS_MODELS, equation_of_state, pressure_force,
                                    pressure_force_density_weighted)
from .physics.elasticity_paper import deformation_gradient, elastic_force, stvk_stress
from .physics.viscosity_paper import viscosity_force
from .physics.surface_tension_mueller2003 import mueller_force
from .physics.particle_shifting_lind2012 import (apply_shift, concentration_gradient,
                                                 shift_displacements)
from .physics.surface_tension_paper import (capillary_time_step, coefficient_tables,
                                            colour_gradient, colour_volume, curvature_force,
                                            smoothed_curvature_force, smoothed_normals)
from .state import Kind


class Unstable(Exception):
    """The run cannot go on; ``quantity`` and ``ids`` (moving-particle ids) say why."""

    def __init__(self, message: str, quantity: str, ids=()):
        super().__init__(message)
        self.quantity = quantity
        self.ids = np.asarray(ids, dtype=np.int64)


class Pass:
    name = "pass"

    def run(self, sim) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def dt_limits(self, sim, v_max: float, a_max: float):
        """(limit name, seconds) pairs this pass imposes on the next step."""
        return ()

    def frame_fields(self, sim) -> dict:
        """Extra per-particle fields (moving particles) this pass adds to each frame."""
        return {}


class _Buffers:
    """Per-particle work arrays sized to the state's capacity (emitters append particles)."""

    def __init__(self, **fields):
        self.fields = fields  # name -> trailing shape
        self.cap = -1

    def views(self, state):
        if self.cap < state.capacity:
            self.cap = state.capacity
            for k, shape in self.fields.items():
                dt = np.int8 if k == "reliable" else np.float64
                setattr(self, "_" + k, np.zeros((self.cap,) + shape, dtype=dt))
        return tuple(getattr(self, "_" + k)[:state.n] for k in self.fields)


class Neighbors(Pass):
    name = "neighbors"

    def run(self, sim):
        sim.start, sim.index = sim.cells.build(sim.state.x, sim.state.n_boundary)
        sim.blocks = sim.cells.blocks  # the rows per thread, for the pair loops


class Density(Pass):
    name = "density"

    def __init__(self, model: str):
        self.model = DENSITY_MODELS[model]

    def run(self, sim):
        s = sim.state
        compute_density(self.model, sim.kernels.value, sim.H, s.n_boundary, s.x, s.mass,
                        s.rest_density, s.volume, sim.start, sim.index, s.density,
                        sim.blocks)


class EquationOfState(Pass):
    name = "eos"

    def __init__(self, eos: str, c: float, gamma: float, clamp: bool,
                 stiffness_density: float = 0.0):
        self.eos = EOS_MODELS[eos]
        self.c2 = c * c
        self.gamma = float(gamma)
        self.clamp = bool(clamp)
        self.stiffness_density = float(stiffness_density)

    def run(self, sim):
        s = sim.state
        equation_of_state(self.eos, self.c2, self.gamma, self.clamp, s.n_boundary, s.density,
                          s.rest_density, s.pressure, self.stiffness_density)


class BodyForce(Pass):
    """Resets the force accumulator to ``m g(t)``; g(t) ramps up over ``ramp`` seconds."""

    name = "body_force"

    def __init__(self, gravity, ramp: float):
        self.g0 = np.asarray(gravity, dtype=np.float64)
        self.ramp = float(ramp)

    def gravity(self, t: float) -> np.ndarray:
        if self.ramp > 0.0 and t < self.ramp:
            # PySPH hydrostatic_tank damping ramp (physics.md §9.1)
            return self.g0 * 0.5 * (math.sin((-0.5 + t / self.ramp) * math.pi) + 1.0)
        return self.g0

    def run(self, sim):
        s = sim.state
        reset_to_weight(s.n_boundary, s.mass, self.gravity(sim.t), s.force)

    def dt_limits(self, sim, v_max, a_max):
        if a_max > 0.0:
            return (("force", sim.rule.force_factor * math.sqrt(sim.h / a_max)),)
        return ()


class PressureForce(Pass):
    name = "pressure"

    def __init__(self, c: float):
        self.c = float(c)

    def run(self, sim):
        s = sim.state
        pressure_force(sim.kernels.gradient, sim.H, s.n_boundary, s.x, s.volume, s.pressure,
                       sim.start, sim.index, s.force)

    def dt_limits(self, sim, v_max, a_max):
        # physics.md §4.2's graphics form divides by c (1 + 0.6 alpha) as well: left out,
        # as in PySPH's cfl h / (c + v). At the shipped alpha <= 0.1 that factor is at most
        # 6%; at large alpha the artificial viscosity's own viscous limit binds (alpha >
        # 3.1); the hard cases at alpha = 2 (tests/test_hard_cases.py) run at up to 2.2x
        # that form's step and stay stable.
        return (("acoustic_cfl", sim.rule.cfl * sim.h / (self.c + v_max)),)


class PressureForceDensityWeighted(PressureForce):
    """Eq. (6) with Adami et al. 2013's density-weighted pair pressure between fluids of
    different rest density (``physics.pressure.interface``); built only for scenes with
    two or more fluid densities, so one-fluid scenes run :class:`PressureForce`."""

    def run(self, sim):
        s = sim.state
        pressure_force_density_weighted(sim.kernels.gradient, sim.H, s.n_boundary, s.x,
                                        s.volume, s.pressure, s.rest_density, s.kind,
                                        sim.start, sim.index, s.force)


class Viscosity(Pass):
    name = "viscosity"

    def __init__(self, nu_max: float):
        self.nu_max = float(nu_max)

    def run(self, sim):
        s = sim.state
        viscosity_force(sim.kernels.laplacian, sim.kernels.gradient, sim.H, s.n_boundary, s.x,
                        s.v, s.volume, s.viscosity, sim.start, sim.index, s.force)

    def dt_limits(self, sim, v_max, a_max):
        # nu_max: the largest effective kinematic viscosity (mu_a + mu_b) / (2 rho_a) of
        # Eq. (7) over the materials present (viscosity_paper.max_effective_viscosity);
        # it does not bind in any shipped scene (duck_float: 2e-3 s against the acoustic
        # 1.8e-4 s).
        if self.nu_max > 0.0:
            return (("viscous", sim.rule.viscous_factor * sim.h * sim.h / self.nu_max),)
        return ()


class ArtificialViscosity(Pass):
    name = "artificial_viscosity"

    def __init__(self, alpha: float, c: float):
        self.alpha = float(alpha)
        self.c = float(c)

    def run(self, sim):
        s = sim.state
        artificial_viscosity_force(sim.kernels.gradient, sim.H, self.alpha, self.c, s.n_boundary,
                                   s.x, s.v, s.mass, s.density, s.rest_density, s.volume,
                                   sim.start, sim.index, s.force)

    def dt_limits(self, sim, v_max, a_max):
        # effective nu = alpha h c / 10 (physics.md §4.2) under the viscous limit
        nu = self.alpha * sim.h * self.c / 10.0
        if nu > 0.0:
            return (("viscous", sim.rule.viscous_factor * sim.h * sim.h / nu),)
        return ()


class PressureAndArtificialViscosity(Pass):
    """The pressure and artificial-viscosity forces in one traversal of the neighbour lists
    (the two passes one after the other, to round-off; ``physics/pressure_av_fused.py``)."""

    name = "pressure_and_artificial_viscosity"

    def __init__(self, pressure: PressureForce, av: ArtificialViscosity):
        self.pressure = pressure
        self.av = av

    def run(self, sim):
        s = sim.state
        pressure_and_viscosity_force(sim.kernels.gradient, sim.H, self.av.alpha, self.av.c,
                                     s.n_boundary, s.x, s.v, s.mass, s.density,
                                     s.rest_density, s.volume, s.pressure, sim.start,
                                     sim.index, s.force, sim.blocks)

    def dt_limits(self, sim, v_max, a_max):
        return (tuple(self.pressure.dt_limits(sim, v_max, a_max))
                + tuple(self.av.dt_limits(sim, v_max, a_max)))


class Emit(Pass):
    """Nozzles: append the disc layers due by now (paper Fig. 1's water stream)."""

    name = "emit"

    def __init__(self, emitters):
        self.emitters = list(emitters)

    def run(self, sim):
        s = sim.state
        for e in self.emitters:
            for te in e.layers_due(sim.t):
                age = sim.t - te
                m = len(e.disc)
                v = e.direction * e.spec.speed
                s.append(kind=np.full(m, Kind.FLUID, np.int8), body=np.full(m, e.body_id),
                         id=s.next_ids(m), phase=np.full(m, e.phase), x=e.disc + v * age,
                         v=np.tile(v, (m, 1)), mass=np.full(m, e.mass),
                         rest_density=np.full(m, e.rest_density),
                         density=np.full(m, e.rest_density),
                         volume=np.full(m, e.mass / e.rest_density),
                         viscosity=np.full(m, e.viscosity))
                e.emitted_layers += 1
                e.emitted += m


class ElasticStress(Pass):
    """Deformation gradient, Green strain and St. Venant-Kirchhoff stress (Eq. (4))."""

    name = "elastic_stress"

    def __init__(self, rest, lam, mu, p_wave: float):
        self.rest = rest
        self.lam = lam
        self.mu = mu
        self.p_wave = float(p_wave)
        n = len(rest.particles)
        self.F = np.zeros((n, 3, 3))
        self.P = np.zeros((n, 3, 3))
        self.psi = np.zeros(n)

    def run(self, sim):
        r = self.rest
        deformation_gradient(sim.state.x, r.particles, r.V0, r.start, r.index, r.G, r.L, self.F)
        stvk_stress(self.F, r.Q, self.lam, self.mu, self.P, self.psi)

    def dt_limits(self, sim, v_max, a_max):
        # elastic CFL on the P-wave speed; the lightest, stiffest solid sets it (§4.2).
        # A solid also carries the EOS pressure (elasticity_paper's docstring), so its
        # compressive waves run at about sqrt(c^2 + c_p^2), not max(c, c_p) as the acoustic
        # and elastic limits take together: the effective CFL number is then up to 1.16 x
        # 0.4 = 0.46 (duck_float; duck_sink 1.13x, duck_stream 1.05x). Kept, measured
        # stable: at 0.6 the duck scenes ran whole without trouble (README, Performance);
        # taking the sum would cost duck_sink 13% more steps.
        return (("elastic", sim.rule.cfl * sim.h / (self.p_wave + v_max)),)


class ElasticForce(Pass):
    name = "elastic_force"

    def __init__(self, stress: ElasticStress):
        self.stress = stress

    def run(self, sim):
        r = self.stress.rest
        elastic_force(r.particles, r.V0, r.start, r.index, r.G, r.L, self.stress.P,
                      sim.state.force)


class SurfaceTensionPaper(Pass):
    """Paper Eqs. (9)-(12): colour gradient and normals (this pass), then curvature and force."""

    name = "surface_normal"

    def __init__(self, sigma_air, sigma_pair, threshold: float, capillary_dt: float):
        self.sigma_air = np.asarray(sigma_air, dtype=np.float64)
        self.sigma_pair = np.asarray(sigma_pair, dtype=np.float64)
        self.threshold = float(threshold)
        self.capillary_dt = float(capillary_dt)
        self.buf = _Buffers(grad_c=(3,), stress_dir=(3,), normal=(3,), reliable=(),
                            kappa=(), vol=(), delta=(), area_norm=(), normal_s=(3,), weight=())
        self.normal_smoothing = False  # set by SurfaceCurvature

    def run(self, sim):
        s = sim.state
        grad_c, sdir, normal, reliable, _, vol, delta, _, _, weight = self.buf.views(s)
        colour_volume(s.n_boundary, s.volume, s.mass, s.rest_density, vol)
        colour_gradient(sim.kernels.gradient, sim.H, sim.h, self.threshold, s.n_boundary, s.x,
                        vol, s.density, s.phase, self.sigma_air, self.sigma_pair,
                        sim.start, sim.index, grad_c, sdir, normal, reliable, weight, delta)

    def dt_limits(self, sim, v_max, a_max):
        return (("capillary", self.capillary_dt),)

    def frame_fields(self, sim):
        s = sim.state
        grad_c, _, normal, _, kappa, _, _, _, normal_s, _ = self.buf.views(s)
        if self.normal_smoothing:
            normal = normal_s
        m = s.moving
        return {"normal": normal[m].astype(np.float32),
                "curvature": kappa[m].astype(np.float32)}


class SurfaceCurvature(Pass):
    """Eq. (12): reproducing-divergence curvature of the normals, and the CSF force."""

    name = "surface_curvature"

    def __init__(self, normals: SurfaceTensionPaper, smoothing: bool, normal_smoothing: bool):
        self.normals = normals
        self.smoothing = bool(smoothing)
        self.normal_smoothing = normals.normal_smoothing = bool(normal_smoothing)
        self.buf = _Buffers(kappa_raw=())

    def run(self, sim):
        s = sim.state
        _, sdir, normal, reliable, kappa, vol, delta, lam, normal_s, om = self.normals.buf.views(s)
        if self.normal_smoothing:
            smoothed_normals(sim.kernels.value, sim.H, s.n_boundary, s.x, vol, s.phase, reliable,
                             om, normal, sim.start, sim.index, normal_s)
            normal = normal_s
        if not self.smoothing:
            curvature_force(sim.kernels.gradient, sim.H, s.n_boundary, s.x, vol, s.phase,
                            normal, reliable, om, sdir, delta, sim.start, sim.index, kappa,
                            lam, s.force)
            return
        (raw,) = self.buf.views(s)
        curvature_force(sim.kernels.gradient, sim.H, s.n_boundary, s.x, vol, s.phase,
                        normal, reliable, om, sdir, delta, sim.start, sim.index, raw, lam,
                        s.force, False)
        smoothed_curvature_force(sim.kernels.value, sim.H, s.n_boundary, s.x, vol, s.phase,
                                 reliable, om, raw, normal, sdir, lam, sim.start, sim.index,
                                 kappa, s.force)


class SurfaceTensionMueller(Pass):
    """Paper Eq. (8), Müller 2003's colour-field CSF."""

    name = "surface_tension"

    def __init__(self, sigma_air, threshold: float, capillary_dt: float):
        self.sigma_air = np.asarray(sigma_air, dtype=np.float64)
        self.threshold = float(threshold)
        self.capillary_dt = float(capillary_dt)
        self.buf = _Buffers(colour=(), kappa=())

    def run(self, sim):
        s = sim.state
        colour, kappa = self.buf.views(s)
        mueller_force(sim.H, sim.h, self.threshold, s.n_boundary, s.x, s.volume, s.phase,
                      self.sigma_air, sim.start, sim.index, colour, kappa, s.force)

    def dt_limits(self, sim, v_max, a_max):
        return (("capillary", self.capillary_dt),)

    def frame_fields(self, sim):
        s = sim.state
        colour, kappa = self.buf.views(s)
        m = s.moving
        return {"colour": colour[m].astype(np.float32),
                "curvature": kappa[m].astype(np.float32)}


def surface_tension_passes(scene, asm):
    """The surface-tension passes of a scene (empty when it names none)."""
    st = scene.physics.surface_tension
    if st is None:
        return []
    sigma_air, sigma_pair = coefficient_tables(scene.materials, st.pairs)
    involved = [m.density for k, m in enumerate(scene.materials)
                if sigma_air[k] > 0.0 or sigma_pair[k].max() > 0.0]
    sigma_max = max(float(sigma_air.max()), float(sigma_pair.max()))
    dt_cap = capillary_time_step(scene.simulation.time_step.capillary_factor, min(involved),
                                 asm.h, sigma_max)
    if st.model == "mueller2003":
        return [SurfaceTensionMueller(sigma_air, st.normal_threshold, dt_cap)]
    normals = SurfaceTensionPaper(sigma_air, sigma_pair, st.normal_threshold, dt_cap)
    return [normals, SurfaceCurvature(normals, st.curvature_smoothing, st.normal_smoothing)]


class Hold(Pass):
    """Clamped supports: held solid particles go back to rest after each step."""

    name = "hold"

    def __init__(self, held, x_rest):
        self.held = np.asarray(held, dtype=np.int64)
        self.x_rest = np.asarray(x_rest, dtype=np.float64).copy()

    def run(self, sim):
        s = sim.state
        s.x[self.held] = self.x_rest
        s.v[self.held] = 0.0


class TimeStep(Pass):
    """dt = min over every pass's limit, the rule's cap and the time left to the next frame."""

    name = "time_step"

    def __init__(self, passes):
        self.passes = tuple(passes)

    def run(self, sim):
        s = sim.state
        m = s.n - s.n_boundary
        if sim.v2.shape[0] != m:
            sim.v2 = np.empty(m)
            sim.a2 = np.empty(m)
        speeds(s.n_boundary, s.v, s.force, s.mass, sim.v2, sim.a2)
        v_max = math.sqrt(float(sim.v2.max())) if m else 0.0
        a_max = math.sqrt(float(sim.a2.max())) if m else 0.0
        if not (math.isfinite(v_max) and math.isfinite(a_max)):
            bad = np.nonzero(~np.isfinite(sim.v2) | ~np.isfinite(sim.a2))[0]
            raise Unstable("velocity or acceleration is not finite", "acceleration", bad)
        dt, which = sim.rule.max, "max"
        for p in self.passes:
            for name, value in p.dt_limits(sim, v_max, a_max):
                if value < dt:
                    dt, which = value, name
        if dt < sim.rule.min:
            fast = np.argsort(-sim.a2)[:10]
            raise Unstable(f"time step {dt:.3e} s ({which} limit) fell below "
                           f"simulation.time_step.min = {sim.rule.min:.3e} s "
                           f"(max speed {v_max:.3g} m/s, max acceleration {a_max:.3g} m/s^2)",
                           "time_step", fast)
        left = sim.t_next_frame - sim.t
        if dt >= left:
            dt, which = left, "frame"
        elif dt > 0.5 * left:
            # two even steps instead of one full step and a sliver; counted under its own
            # name so that run.json's limited_by says why the step was shorter than its limit
            dt, which = 0.5 * left, "frame_split"
        sim.dt = dt
        sim.dt_limit = which
        sim.v_max = v_max


class Integrate(Pass):
    name = "integrate"

    def run(self, sim):
        s = sim.state
        m = s.n - s.n_boundary
        if sim.health.shape[0] != m:
            sim.health = np.zeros(m, dtype=np.int8)
            sim.clamped = np.zeros(m, dtype=np.int8)
        integrate(sim.dt, s.n_boundary, s.x, s.v, s.force, s.mass, sim.box_lo, sim.box_hi,
                  sim.walled, sim.escape, sim.health, sim.clamped)
        if sim.health.any():
            bad = np.nonzero(sim.health)[0]
            codes = sim.health[bad]
            if np.any(codes == 1):
                ids = bad[codes == 1]
                raise Unstable("position or velocity is not finite", "velocity", ids)
            raise Unstable("particles went through a wall and left the container", "position", bad)
        sim.clamp_count += int(sim.clamped.sum())


class ParticleShifting(Pass):
    """Lind et al. 2012 particle shifting, after the integration (a deviation from the
    paper: see physics/particle_shifting_lind2012.py)."""

    name = "particle_shifting"

    def __init__(self, coefficient: float, threshold: float, max_shift: float):
        self.coefficient = float(coefficient)
        self.threshold = float(threshold)
        self.max_shift = float(max_shift)
        self.buf = _Buffers(grad_c=(3,), dr=(3,))

    def run(self, sim):
        s = sim.state
        grad_c, dr = self.buf.views(s)
        # the neighbour lists of this step: positions moved by v dt since, << H
        concentration_gradient(sim.kernels.gradient, sim.H, s.n_boundary, s.x, s.volume,
                               sim.start, sim.index, grad_c)
        shift_displacements(sim.kernels.value, sim.H, sim.h, self.coefficient, self.threshold,
                            self.max_shift, s.n_boundary, s.x, s.volume, s.kind, grad_c,
                            sim.start, sim.index, dr)
        apply_shift(s.n_boundary, s.x, dr)


def build_passes(scene, asm):
    """The step for this scene: only the passes its effects call for."""
    ph = scene.physics
    sim = scene.simulation
    c = asm.c
    pre: list[Pass] = []
    if asm.emitters:
        pre.append(Emit(asm.emitters))
    forces: list[Pass] = [BodyForce(sim.gravity, sim.gravity_ramp)]
    needs_density = ph.pressure is not None or ph.viscosity is not None \
        or ph.artificial_viscosity is not None or ph.surface_tension is not None \
        or ph.particle_shifting is not None
    if needs_density:  # elasticity alone works on its rest neighbours: no search needed
        pre += [Neighbors(), Density(sim.density_model)]
    if ph.pressure is not None:
        used = {b.material for b in scene.bodies} | {e.material for e in scene.emitters}
        rho = [m.density for m in scene.materials if m.name in used]
        stiff, c_fast = 0.0, c
        if ph.pressure.multiphase == "same_stiffness" and len(set(rho)) > 1:
            # one stiffness rho_max c^2 for all: the lightest material's sound speed is
            # c sqrt(rho_max / rho_min), and it sets the acoustic limit
            stiff = max(rho)
            c_fast = c * math.sqrt(max(rho) / min(rho))
        pre.append(EquationOfState(ph.pressure.eos, c, ph.pressure.tait_exponent,
                                   ph.pressure.negative_pressure == "clamp", stiff))
        fluid_rho = {m.density for m in scene.materials
                     if m.name in used and m.kind == "fluid"}
        if ph.pressure.interface == "density_weighted" and len(fluid_rho) > 1:
            forces.append(PressureForceDensityWeighted(c_fast))
        else:
            forces.append(PressureForce(c_fast))
    fuse = (ph.artificial_viscosity is not None and ph.pressure is not None
            and type(forces[-1]) is PressureForce)
    if fuse:
        # one traversal for both (the costliest pair of force loops); the viscosity then
        # follows them, where otherwise it comes between (a different order of summation)
        # the artificial viscosity takes the base c even with same_stiffness, where the
        # light phase's own sound speed is c_fast: its damping there is sqrt(rho_max /
        # rho_min) weaker than Monaghan's for that phase (the hard cases with
        # same_stiffness run with it: tests/test_hard_cases.py)
        forces[-1] = PressureAndArtificialViscosity(
            forces[-1], ArtificialViscosity(ph.artificial_viscosity.alpha, c))
    if ph.viscosity is not None:
        forces.append(Viscosity(asm.nu_max))
    if ph.artificial_viscosity is not None and not fuse:
        forces.append(ArtificialViscosity(ph.artificial_viscosity.alpha, c))
    forces += surface_tension_passes(scene, asm)
    if asm.rest is not None:
        stress = ElasticStress(asm.rest, asm.lame_lambda, asm.lame_mu, asm.p_wave_max)
        forces += [stress, ElasticForce(stress)]
    steps = pre + forces
    post: list[Pass] = []
    if ph.particle_shifting is not None:
        ps = ph.particle_shifting
        post.append(ParticleShifting(ps.coefficient, ps.surface_threshold, ps.max_shift))
    if asm.held is not None and len(asm.held):
        post.append(Hold(asm.held, asm.state.x[asm.held]))
    return tuple(steps + [TimeStep(steps), Integrate()] + post)
