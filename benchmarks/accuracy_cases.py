"""Cases of ``accuracy_cost.py``: what each knob costs in time and buys in accuracy.

A case is a plain dict (JSON- and pickle-able): a study (which reference it is measured
against), a knob and its value, and the ``--set`` overrides that realise it on a shipped
scene. :func:`run_case` runs one case in the calling process and returns its error against
the reference and its wall time per simulated second; :func:`execute` runs many, each in
its own worker process, with ``concurrent.futures.ProcessPoolExecutor`` (default) or on a
Dask cluster (``scheduler=ADDRESS``; this file is shipped to the workers with
Dask's ``UploadFile`` worker plugin, so a worker needs only ``sphsolid`` installed).

This module imports nothing from ``benchmarks/`` or ``tests/`` so that it can travel alone.

Studies (the reference each one is measured against):

* ``hydrostatic``: ``scenes/hydrostatic_tank.toml`` as a slab 4 particles deep between
  glass walls; the time-averaged pressure against rho0 g depth over the middle 80% of the
  depth, worst bin, relative to rho0 g H (docs/validation.md (Hydrostatic tank)).
* ``dam_break``: ``scenes/dam_break.toml`` as a slab 4 particles deep; the front against
  Martin & Moyce (1952), worst relative error over their points (tests/physics/test_validation.py).
* ``two_fluids``: ``scenes/two_fluids.toml`` as a slab 0.08 m deep; two fluids 1:10 at
  rest: the light fluid's rms speed (largest over the run; exact answer 0) relative to the
  free-fall speed sqrt(2 g 0.15 m).
* ``cantilever``: ``scenes/elastic_plate.toml`` without its glass walls (container type
  "none"; the beam never touches them); the first-mode period against
  Euler-Bernoulli, (1.8751/L)^2 t sqrt(E / (12 rho)) (tests/physics/test_validation_solids.py).
* ``droplet``: ``scenes/droplet.toml``; the l = 2 oscillation period against Rayleigh,
  2 pi / sqrt(8 sigma / (rho R^3)).
* ``curvature``: ``scenes/droplet.toml`` made a sphere of R = 1 cm with a viscosity of
  1e-4 m^2/s, as in tests/physics/test_validation_surface_tension.py: the drop relaxes from its
  lattice for 0.4 s, then the case's own surface-tension model computes the curvature on
  those particles. Error: |mean kappa_i r_i / 2 - 1| over the particles that have a normal
  (r_i: the distance from the centre, the radius of the sphere through i). Beside it, the
  mean kappa / (2 / R) and the Young-Laplace jump: the mean pressure within R/2 of the
  centre over the last third of the run against 2 sigma / R.

Wall time is the stepping alone, without the first step (it holds Numba's compilation or
cache load), divided by the simulated time it covered.

Round-off realisations: a case with ``perturb_seed`` k > 0 starts from its lattice with
its fluid particles stored in another order (sorted by cell, at random within a cell,
seeded by k: every neighbour sum then runs in another order, nothing else changes) and
every moving particle displaced by at most ``PERTURB_AMPLITUDE`` d (uniform, seeded by k);
k = 0 (or none) is the lattice as built. One summation order is one sample of a fragile
case's error, so ``accuracy_cost.py`` runs each repeat from its own realisation and reports
the median error and its range. The displacement alone moves the error much less than the
reordering: the damped tank forgets it, while the storage order changes the rounding of
every step.
"""
from __future__ import annotations

import math
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parent.parent / "scenes"

# Martin & Moyce 1952, n^2 = 2, as digitised in PySPH's db_exp_data.py
# (docs/validation.md (Dam break)), the same points as tests/physics/test_validation.py:
# (T, Z), T = t sqrt(2 g / a), Z = front / a.
MARTIN_MOYCE = {
    "a=1.125in": [(0.849, 1.245), (1.212, 1.443), (1.602, 1.884), (2.283, 2.689), (2.950, 3.728)],
    "a=2.25in": [(0.832, 1.217), (1.219, 1.474), (1.997, 2.292), (2.547, 2.995)],
}

#: largest initial displacement of a perturbed start, in particle spacings: far below
#: any physical scale, a round-off-sized change (tests/physics/test_hard_cases.py uses the same)
PERTURB_AMPLITUDE = 1e-9

# the shipped defaults: the paper's operating point (every other knob is the scene's own)
DEFAULTS = {"speed_factor": 10.0, "kernel": "cubic", "support_ratio": None,
            "density_model": "number_density", "surface_tension": "paper_eq10",
            "kernel_correction": True}


# ----------------------------------------------------------------------------- helpers
SCENE_OF = {"hydrostatic": "hydrostatic_tank.toml", "dam_break": "dam_break.toml",
            "two_fluids": "two_fluids.toml", "cantilever": "elastic_plate.toml",
            "droplet": "droplet.toml", "curvature": "droplet.toml"}


def _load(case, overrides, edit=None):
    """The case's scene with ``overrides`` (then ``edit(scene)``, if given). The scene's text
    travels in the case (``scene_toml``, filled in by :func:`execute`), so a remote worker
    needs no checkout."""
    import tempfile

    from sphsolid import api

    name = SCENE_OF[case["study"]]
    text = case.get("scene_toml")
    with tempfile.TemporaryDirectory(prefix="sphsolid_case_") as tmp:
        path = SCENES / name
        if text is not None:
            path = Path(tmp) / name
            path.write_text(text)
        scene = api.load_scene(path, list(overrides))
        if edit is not None:
            scene = edit(scene)
        sim = api.simulation(scene)
    seed = case.get("perturb_seed") or 0
    if seed:
        perturb(sim, seed, float(scene.simulation.particle_spacing))
    return sim


def perturb(sim, seed: int, d: float) -> None:
    """Round-off realisation ``seed`` of a freshly built simulation (the module doc): its
    fluid particles renumbered by cell, at random within a cell (solids keep their slots:
    their rest configuration is by index), then every moving particle displaced by at most
    ``PERTURB_AMPLITUDE`` d."""
    s = sim.state
    nb, n = s.n_boundary, s.n
    rng = np.random.default_rng(seed)
    slots = nb + np.flatnonzero(s.kind[nb:n] == 0)  # Kind.FLUID
    if len(slots) > 1:
        order = np.lexsort((rng.random(len(slots)), sim.cells.cell_keys(s.x[slots])))
        s.permute(slots, slots[order])
    s.x[nb:n] += PERTURB_AMPLITUDE * d * rng.uniform(-1.0, 1.0, (n - nb, 3))
    sim.cells.invalidate()  # neighbours, density and pressure of the moved particles
    sim.refresh_fields()


class Clock:
    """Steps a simulation to given times; sums the wall time of every step but the first."""

    def __init__(self, sim):
        self.sim = sim
        self.wall = 0.0
        self.first = None
        self.t_first = 0.0
        self.max_density_error = None  # no fluid: stays None

    def to(self, t: float) -> None:
        sim = self.sim
        sim.t_next_frame = t
        while sim.t < t:
            a = time.perf_counter()
            sim.step()
            dt = time.perf_counter() - a
            if self.first is None:
                self.first, self.t_first = dt, sim.t
            else:
                self.wall += dt

    def sample_density_error(self) -> None:
        s = self.sim.state
        sl = s.moving
        fluid = s.kind[sl] == 0  # Kind.FLUID
        rho, rho0 = s.density[sl][fluid], s.rest_density[sl][fluid]
        if len(rho):  # compression, as in run.json (free-surface particles read low)
            self.max_density_error = max(self.max_density_error or 0.0,
                                         float(np.max(rho / rho0 - 1.0)), 0.0)

    def record(self) -> dict:
        sim = self.sim
        span = max(sim.t - self.t_first, 1e-300)
        return {"steps": sim.steps, "simulated_s": sim.t, "wall_stepping_s": self.wall,
                "first_step_s": self.first, "wall_per_sim_s": self.wall / span,
                "moving_particles": sim.state.n - sim.state.n_boundary,
                "wall_particles": sim.state.n_boundary,
                "dt_mean_s": sim.dt_stats["sum"] / max(sim.steps, 1),
                "max_density_error": self.max_density_error}


def _crossing_period(ts, ys) -> tuple[float | None, int]:
    """Period of an oscillation from the zero crossings of ys - midrange (both ways)."""
    ts, ys = np.asarray(ts), np.asarray(ys)
    if len(ys) < 3:
        return None, 0
    yc = ys - 0.5 * (ys.max() + ys.min())
    cross = [ts[i] - yc[i] * (ts[i + 1] - ts[i]) / (yc[i + 1] - yc[i])
             for i in range(len(yc) - 1) if (yc[i] > 0) != (yc[i + 1] > 0) and yc[i + 1] != yc[i]]
    if len(cross) < 2:
        return None, len(cross)
    return float(2.0 * np.mean(np.diff(cross))), len(cross)


# ----------------------------------------------------------------------------- studies
def run_hydrostatic(case) -> dict:
    q = case["quick"]
    d = case["d"]
    depth = 4 * d
    sets = [f"simulation.particle_spacing={d}", f"container.upper=[0.2, {depth}, 0.4]",
            f"bodies[0].upper=[0.2, {depth}, 0.3]"] + case["overrides"]
    rho0, g, Hw = 1000.0, 9.81, 0.3
    t_end, t_avg, ramp = (0.6, 0.4, 0.2) if q else (3.5, 2.5, 1.0)
    sets += [f"simulation.end_time={t_end}", f"simulation.gravity_ramp={ramp}"]
    sim = _load(case, sets)
    clock = Clock(sim)
    s = sim.state
    edges = np.linspace(0.1 * Hw, 0.9 * Hw, 9)
    sums = np.zeros((len(edges) - 1, 2))
    samples = 0
    t = 0.0
    while t < t_end - 1e-9:
        t = round(t + 0.05, 10)
        clock.to(t)
        clock.sample_density_error()
        if t < t_avg - 1e-9:
            continue
        z, p = s.x[s.moving, 2], s.pressure[s.moving]
        for b, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
            sel = (z >= lo) & (z < hi)
            if sel.any():
                sums[b] += [p[sel].mean(), rho0 * g * (Hw - z[sel].mean())]
        samples += 1
    mean = sums / max(samples, 1)
    err = (mean[:, 0] - mean[:, 1]) / (rho0 * g * Hw)
    return {"error": float(np.max(np.abs(err))), "error_name": "max |P - rho0 g depth| / (rho0 g H)",
            "bin_errors": err.tolist(), **clock.record()}


def run_dam_break(case) -> dict:
    q = case["quick"]
    a, g = 0.2, 9.81
    d = case["d"]
    depth = 4 * d
    t_end = 0.15 if q else 0.32
    sets = [f"simulation.particle_spacing={d}", f"container.upper=[1.0, {depth}, 0.6]",
            f"bodies[0].upper=[0.2, {depth}, 0.4]", f"simulation.end_time={t_end}"]
    sim = _load(case, sets + case["overrides"])
    clock = Clock(sim)
    s = sim.state
    scale = math.sqrt(2 * g / a)
    T, Z = [0.0], [1.0]
    for k in range(1, int(round(t_end / 0.01)) + 1):
        clock.to(k * 0.01)
        clock.sample_density_error()
        T.append(sim.t * scale)
        Z.append((s.x[s.moving, 0].max() + 0.5 * d) / a)
    errs = []
    for pts in MARTIN_MOYCE.values():
        for te, ze in pts:
            if te <= T[-1] + 1e-9:
                errs.append((float(np.interp(te, T, Z)) - ze) / ze)
    return {"error": float(max(abs(e) for e in errs)) if errs else None,
            "error_name": "worst |Z - Z_MM| / Z_MM", "front_errors": errs,
            "monotone": bool(np.all(np.diff(Z) >= -1e-9)), **clock.record()}


def run_two_fluids(case) -> dict:
    q = case["quick"]
    d = case["d"]
    t_end = 0.2 if q else 1.0
    sets = [f"simulation.particle_spacing={d}", "container.upper=[0.2, 0.08, 0.32]",
            "bodies[0].upper=[0.2, 0.08, 0.15]", "bodies[1].upper=[0.2, 0.08, 0.3]",
            f"simulation.end_time={t_end}"] + (["simulation.gravity_ramp=0.05"] if q else [])
    sim = _load(case, sets + case["overrides"])
    clock = Clock(sim)
    s = sim.state
    light = s.moving.start + np.nonzero(s.body[s.moving] == 1)[0]
    z0 = s.x[light, 2].min()
    bottom = light[np.abs(s.x[light, 2] - z0) < 1e-9]
    zb0 = s.x[bottom, 2].mean()
    vrms, shift = 0.0, 0.0
    n = int(round(t_end / 0.05))
    for k in range(1, n + 1):
        clock.to(0.05 * k)
        clock.sample_density_error()
        speed = np.linalg.norm(s.v[light], axis=1)
        vrms = max(vrms, float(np.sqrt(np.mean(speed ** 2))))
        shift = max(shift, abs(float(s.x[bottom, 2].mean()) - zb0))
    v_ref = math.sqrt(2 * 9.81 * 0.15)
    return {"error": vrms / v_ref, "error_name": "max rms speed of the light fluid / sqrt(2 g 0.15 m)",
            "light_rms_speed": vrms, "interface_shift_d": shift / d, **clock.record()}


def run_cantilever(case) -> dict:
    q = case["quick"]
    t, E, rho = 0.02, 1e7, 1000.0
    L = 0.1 if q else 0.2
    t_end = 0.08 if q else 0.3
    d = case["d"]
    # no glass walls: the beam never reaches them, and 21,000 wall particles would make the
    # neighbour search of a 2,800-particle beam cost 8 times what the beam does
    sets = [f"simulation.particle_spacing={d}", f"simulation.end_time={t_end}",
            'container.type="none"']
    if q:  # a shorter beam: period / 4
        sets += ["bodies[0].upper=[0.1, 0.02, 0.01]", "container.upper=[0.12, 0.04, 0.04]"]
    sim = _load(case, sets + case["overrides"])
    T_eb = 2 * math.pi / ((1.8751 / L) ** 2 * t * math.sqrt(E / (12 * rho)))
    clock = Clock(sim)
    s = sim.state
    dd = sim.asm.d
    tip = s.n_boundary + np.nonzero(s.x[s.moving, 0] > L - dd)[0]
    z0 = s.x[tip, 2].mean()
    ts, zs = [], []
    while sim.t < t_end - 1e-12:
        clock.to(round(sim.t + 0.001, 9))
        ts.append(sim.t)
        zs.append(s.x[tip, 2].mean() - z0)
    period, n = _crossing_period(ts, zs)
    err = abs(period - T_eb) / T_eb if period else None
    return {"error": err, "error_name": "|T - T_EB| / T_EB", "period_s": period,
            "reference_period_s": T_eb, "crossings": n, **clock.record()}


def run_droplet(case) -> dict:
    q = case["quick"]
    sets = list(case["overrides"])
    if case.get("d"):
        sets.append(f"simulation.particle_spacing={case['d']}")
    if q:
        sets.append("simulation.end_time=0.3")
    sim = _load(case, sets)
    scene = sim.scene
    mat = scene.materials[0]
    sigma, rho = mat.surface_tension, mat.density
    ax = scene.bodies[0].semi_axes
    R = float(np.prod(ax)) ** (1.0 / 3.0)  # volume-equivalent radius
    T_r = 2 * math.pi / math.sqrt(8 * sigma / (rho * R ** 3))
    t_end = scene.simulation.end_time
    clock = Clock(sim)
    s = sim.state
    ts, ds = [], []
    step = 0.002
    k = 0
    while sim.t < t_end - 1e-12:
        k += 1
        clock.to(min(round(k * step, 9), t_end))
        x = s.x[s.moving] - s.x[s.moving].mean(axis=0)
        m2 = np.mean(x ** 2, axis=0)
        ts.append(sim.t)
        ds.append(m2[0] - 0.5 * (m2[1] + m2[2]))
        if k % 10 == 0:
            clock.sample_density_error()
    period, n = _crossing_period(ts, ds)
    err = abs(period - T_r) / T_r if period else None
    return {"error": err, "error_name": "|T - T_Rayleigh| / T_Rayleigh", "period_s": period,
            "reference_period_s": T_r, "crossings": n, "radius_m": R, **clock.record()}


#: the static drop of the curvature study (tests/physics/test_validation_surface_tension.py)
DROP_RADIUS = 0.01
DROP_VISCOSITY = 1e-4  # m^2/s: Ohnesorge number 0.12, settles within the run
DROP_RELAX = 0.4  # s


def surface_curvature(sim):
    """Each particle's curvature kappa [1/m] from the surface-tension passes at the
    current positions (0 where a particle has no normal)."""
    sim.refresh_fields()
    for p in sim.passes:
        if p.name in ("body_force", "surface_normal", "surface_curvature", "surface_tension"):
            p.run(sim)
    st = next(p for p in sim.passes if p.name in ("surface_normal", "surface_tension"))
    # the paper model's normal pass holds kappa in its fifth field, Mueller's in its second
    return st.buf.views(sim.state)[4 if st.name == "surface_normal" else 1]


def run_curvature(case) -> dict:
    import dataclasses

    q = case["quick"]
    sets = list(case["overrides"]) + [f"materials[0].kinematic_viscosity={DROP_VISCOSITY}"]
    if case.get("d"):
        sets.append(f"simulation.particle_spacing={case['d']}")
    R = DROP_RADIUS

    def sphere(scene):
        body = dataclasses.replace(scene.bodies[0], shape="sphere", semi_axes=None, radius=R)
        return dataclasses.replace(scene, bodies=(body,))

    sim = _load(case, sets, edit=sphere)
    sigma = sim.scene.materials[0].surface_tension
    exact = 2.0 * sigma / R
    t_end = 0.1 if q else DROP_RELAX
    clock = Clock(sim)
    s = sim.state
    inner = []
    k = 0
    while sim.t < t_end - 1e-12:
        k += 1
        clock.to(min(round(k * 0.02, 9), t_end))
        x = s.x[s.moving]
        r = np.linalg.norm(x - np.median(x, axis=0), axis=1)
        if sim.t > 2.0 * t_end / 3.0:
            inner.append(float(s.pressure[s.moving][r < R / 2].mean()))
        clock.sample_density_error()
    kappa = surface_curvature(sim)[s.moving]
    x = s.x[s.moving]
    r = np.linalg.norm(x - np.median(x, axis=0), axis=1)
    sel = (kappa != 0.0) & (r < 1.5 * R)
    if not sel.any():
        return {"error": None, "error_name": "|mean kappa_i r_i / 2 - 1|", **clock.record()}
    d = float(sim.scene.simulation.particle_spacing)
    R_eff = (np.sum(r < 1.5 * R) * d ** 3 * 3.0 / (4.0 * np.pi)) ** (1.0 / 3.0)
    local = float(np.mean(kappa[sel] * r[sel] / 2.0))
    jump = float(np.mean(inner)) / exact - 1.0 if inner else None
    return {"error": abs(local - 1.0), "error_name": "|mean kappa_i r_i / 2 - 1|",
            "kappa_r_over_2": local, "kappa_over_2_R": float(np.mean(kappa[sel]) * R_eff / 2.0),
            "laplace_jump_error": jump, "surface_particles": int(sel.sum()), **clock.record()}


RUNNERS = {"hydrostatic": run_hydrostatic, "dam_break": run_dam_break,
           "two_fluids": run_two_fluids, "cantilever": run_cantilever, "droplet": run_droplet,
           "curvature": run_curvature}


def run_case(case: dict) -> dict:
    """Run one case here (in this process) and return the case with its measurements."""
    import numba

    from sphsolid.step import Unstable

    numba.set_num_threads(max(1, min(case.get("threads", 1), numba.config.NUMBA_NUM_THREADS)))
    import hashlib

    t0 = time.perf_counter()
    out = dict(case)
    text = out.pop("scene_toml", None)
    if text is not None:
        out["scene_sha256"] = hashlib.sha256(text.encode()).hexdigest()
    try:
        out.update(RUNNERS[case["study"]](case))
        out["status"] = "ok" if out.get("error") is not None else "no_measurement"
    except Unstable as exc:
        out.update({"status": "unstable", "error": None, "message": str(exc)})
    except Exception as exc:  # noqa: BLE001 - a case's failure is a result, not a crash
        out.update({"status": "failed", "error": None, "message": f"{type(exc).__name__}: {exc}"})
    out["process_s"] = time.perf_counter() - t0
    out["numba_threads"] = numba.get_num_threads()
    out["host"] = socket.gethostname()
    out["pid"] = os.getpid()
    return out


# ----------------------------------------------------------------------------- case lists
def _case(study, knob, value, d, overrides=(), quick=False, default=False, label=None):
    return {"study": study, "knob": knob, "value": value, "d": d,
            "overrides": list(overrides), "quick": quick, "default": default,
            "label": label or (f"{knob}={value}" if not default else "shipped defaults")}


def _drop_cases(study, Q, support_ratios):
    """The knobs that the droplet and the curvature study share, on the shipped drop
    (d = 1 mm, R/d = 10, support 2.5 d): the defaults, Mueller's model, two coarser
    spacings and ``support_ratios``."""
    d0 = 0.002 if Q else None
    C = [_case(study, "defaults", None, d0, quick=Q, default=True),
         _case(study, "surface_tension", "mueller2003", d0,
               ['physics.surface_tension.model="mueller2003"'], Q)]
    if not Q:
        for d in (0.0016667, 0.00125):
            C.append(_case(study, "particle_spacing", d, d, quick=Q,
                           label=f"particle_spacing=R/{0.01 / d:.0f}"))
        for sr in support_ratios:
            C.append(_case(study, "support_ratio", sr, d0, [f"simulation.support_ratio={sr}"],
                           Q))
    return C


def build_cases(quick: bool = False) -> list[dict]:
    """Every case. The shipped-defaults case of each study is listed once (``default``)
    and stands in every sweep of that study."""
    C = []
    Q = quick
    # hydrostatic tank (shipped d = 1 cm)
    d0 = 0.04 if Q else 0.01
    C.append(_case("hydrostatic", "defaults", None, d0, quick=Q, default=True))
    for sf in ([20] if Q else [5, 20]):
        C.append(_case("hydrostatic", "speed_factor", sf, d0,
                       [f"physics.pressure.speed_factor={sf}"], Q))
    for d in ([0.05] if Q else [0.02, 0.0125]):
        C.append(_case("hydrostatic", "particle_spacing", d, d, quick=Q))
    if not Q:
        C.append(_case("hydrostatic", "kernel", "mueller2003", d0,
                       ['simulation.kernel="mueller2003"'], Q))
    # dam break (shipped d = 1 cm = a/20)
    d0 = 0.04 if Q else 0.01
    C.append(_case("dam_break", "defaults", None, d0, quick=Q, default=True))
    for sf in ([20] if Q else [5, 20, 40]):
        C.append(_case("dam_break", "speed_factor", sf, d0,
                       [f"physics.pressure.speed_factor={sf}"], Q))
    if not Q:
        # the same speeds of sound with alpha c held at the shipped value: Monaghan's
        # viscosity alpha h c / 10 stays what the scene's alpha = 0.05 was calibrated to at
        # speed factor 10, so these rows separate compressibility from dissipation
        for sf in (20, 40):
            alpha = 0.05 * 10.0 / sf
            C.append(_case("dam_break", "speed_factor", sf, d0,
                           [f"physics.pressure.speed_factor={sf}",
                            f"physics.artificial_viscosity.alpha={alpha:g}"], Q,
                           label=f"speed_factor={sf}, alpha={alpha:g} (alpha c fixed)"))
    if not Q:
        for d in (0.02, 0.04 / 6):
            C.append(_case("dam_break", "particle_spacing", d, d, quick=Q))
        C.append(_case("dam_break", "kernel", "mueller2003", d0,
                       ['simulation.kernel="mueller2003"'], Q))
        for sr in (2.5, 3.0):
            C.append(_case("dam_break", "support_ratio", sr, d0,
                           [f"simulation.support_ratio={sr}"], Q))
    # two fluids (shipped d = 1 cm), density model
    d0 = 0.04 if Q else 0.01
    for d in ([d0] if Q else [d0, 0.02]):
        if d == d0:
            C.append(_case("two_fluids", "defaults", None, d, quick=Q, default=True))
        else:
            C.append(_case("two_fluids", "particle_spacing", d, d, quick=Q))
        C.append(_case("two_fluids", "density_model", "standard", d,
                       ['simulation.density_model="standard"'], Q,
                       label=f"density_model=standard, d={d}"))
    # cantilever (shipped: 6 particles across the 2 cm beam)
    d0 = 0.005 if Q else 0.02 / 6
    C.append(_case("cantilever", "defaults", None, d0, quick=Q, default=True))
    C.append(_case("cantilever", "kernel_correction", False, d0,
                   ["physics.elasticity.kernel_correction=false"], Q))
    if not Q:
        for n in (4, 8):
            C.append(_case("cantilever", "particle_spacing", 0.02 / n, 0.02 / n, quick=Q,
                           label=f"particle_spacing=t/{n}"))
        C.append(_case("cantilever", "support_ratio", 2.5, d0,
                       ["simulation.support_ratio=2.5"], Q))
    # droplet (shipped d = 1 mm, R/d = 10; support 2.5 d)
    C += _drop_cases("droplet", Q, (2.0,))
    if not Q:
        d0 = None
        # the drop sets its speed of sound directly (2 sigma / R against rho c^2)
        import tomllib

        c0 = tomllib.loads((SCENES / "droplet.toml").read_text()).get(
            "physics", {}).get("pressure", {}).get("speed_of_sound")
        for c in (1.0, 10.0):
            if c0 is None or abs(c - c0) > 1e-9:
                C.append(_case("droplet", "speed_of_sound", c, d0,
                               [f"physics.pressure.speed_of_sound={c}"], Q))
    # curvature of the relaxed static drop (the same drop)
    C += _drop_cases("curvature", Q, (2.0, 3.0))
    # the acoustic CFL number of the time step (shipped 0.4): fewer, longer steps (last,
    # so that the other cases keep their ids)
    if not Q:
        shipped_d = {c["study"]: c["d"] for c in C if c["default"]}
        for study in ("hydrostatic", "dam_break", "two_fluids", "cantilever"):
            d = shipped_d[study]
            for cfl in (0.2, 0.6):
                C.append(_case(study, "cfl", cfl, d, [f"simulation.time_step.cfl={cfl}"], Q,
                               label=f"time_step.cfl={cfl}"))
    # the implicit pressure (physics.pressure.model = "dfsph") at its default tolerances
    # (0.01% each) and at ten times looser and tighter density tolerances (last again)
    if not Q:
        for study in ("hydrostatic", "dam_break", "two_fluids"):
            d = shipped_d[study]
            C.append(_case(study, "solver", "dfsph", d, ['physics.pressure.model="dfsph"'], Q,
                           label="dfsph"))
            for tol in (1e-3, 1e-5):
                C.append(_case(study, "solver", f"dfsph {tol:g}", d,
                               ['physics.pressure.model="dfsph"',
                                f"physics.pressure.density_tolerance={tol}"], Q,
                               label=f"dfsph, density_tolerance={tol:g}"))
    for i, c in enumerate(C):
        c["id"] = i
    return C


# ----------------------------------------------------------------------------- execution
def execute(cases: list[dict], workers: int | None = None, scheduler: str | None = None,
            threads: int = 1, progress=print, perturb_seed: int = 0) -> list[dict]:
    """Run ``cases`` in parallel, one worker process per case at a time; results in case order.
    Every case starts from the round-off realisation ``perturb_seed`` (0: the lattice).

    ``scheduler=None``: a local ``ProcessPoolExecutor`` (spawned processes: Numba's OpenMP
    layer is not fork-safe; a fresh process per case) with ``workers`` processes (default:
    cores // threads). ``scheduler=ADDRESS``: the Dask scheduler there (``dask.distributed``)."""
    cases = [dict(c, threads=threads, perturb_seed=perturb_seed,
                  scene_toml=c.get("scene_toml") or (SCENES / SCENE_OF[c["study"]]).read_text())
             for c in cases]
    results: dict[int, dict] = {}
    if scheduler is None:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        n = workers or max(1, (os.cpu_count() or 1) // max(threads, 1))
        # spawned children unpickle run_case by module name: they copy the parent's
        # sys.path, so this file's folder must be on it while the pool runs
        here = str(Path(__file__).resolve().parent)
        added = here not in sys.path
        if added:
            sys.path.insert(0, here)
        try:
            with ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"),
                                     max_tasks_per_child=1) as pool:
                futs = {pool.submit(run_case, c): c["id"] for c in cases}
                for f in as_completed(futs):
                    r = f.result()
                    results[futs[f]] = r
                    progress(_line(r, len(results), len(cases)))
        finally:
            if added:
                sys.path.remove(here)
    else:
        from dask.distributed import Client, as_completed
        from distributed.diagnostics.plugin import UploadFile

        with Client(scheduler) as client:
            # to the workers only (they import it): ``Client.upload_file`` has the scheduler
            # import it too, and a LocalCluster's scheduler runs in this process, where
            # that reloaded this module from the copy in Dask's scratch folder (its
            # ``SCENES`` then pointed there)
            client.register_plugin(UploadFile(__file__))
            futs = client.map(run_case, cases, pure=False, key=[f"case-{c['id']}" for c in cases])
            index = {f.key: c["id"] for f, c in zip(futs, cases)}
            for f in as_completed(futs):
                r = f.result()
                results[index[f.key]] = r
                progress(_line(r, len(results), len(cases)))
    return [results[c["id"]] for c in cases]


def _line(r, k, n) -> str:
    err = f"{r['error']:.3g}" if r.get("error") is not None else r.get("status")
    w = r.get("wall_per_sim_s")
    return (f"[{k}/{n}] {r['study']:<12s} {r['label']:<32s} error {err:<10s} "
            f"{'' if w is None else f'{w:.3g} s wall per simulated s'}  ({r['status']}, "
            f"{r['process_s']:.0f} s)")
