"""Energy budget of a solid sphere sinking in still water: where the work of gravity goes.

    python benchmarks/sinking_sphere.py                 # ratio 2.5, R = 4 d, d = 1 cm
    python benchmarks/sinking_sphere.py --ratio 5 --alpha 0
    python benchmarks/sinking_sphere.py --quick         # smoke: d = 2 cm, 0.04 s

The case: a near-rigid sphere (E = 1e6 Pa) of density ``ratio`` x water's, radius
``R = radius_d d``, released at rest inside still water (it carves the water's particles)
in a glass box 6.5 R wide (whole spacings), gravity ramped; the shipped pressure (linear
EOS, ``speed_factor`` 10), artificial viscosity (alpha 0.05, as the shipped scenes),
viscosity (Eq. 7, water's nu) and elasticity (corrected gradients).

The step is the package's (``Simulation.advance_to``), with its ``step`` wrapped here:
``state.force`` is copied before and after each force pass, and the pass's share
``dF_p`` (for ``body_force``, which resets the accumulator, the whole weight) is dotted
with the velocity. Power of pass p on phase S (sphere) or W (water):
``P_p = sum_i dF_p,i . v_i``, with ``v`` the velocity at the start of the step (``v_n``,
at which symplectic Euler evaluates nothing but which the forces see) and, beside it,
with the step's mean velocity ``(v_n + v_n+1) / 2``, for which ``sum_p P_p dt`` is
exactly the step's change of kinetic energy (``v_n+1 = v_n + dt F / m``, taken before the
wall clamp, whose change of kinetic energy is counted apart). Work ``W_p = sum over steps of P_p dt``. The pressure and artificial
viscosity run as separate passes (the registry's fusion is not applied; the fused pass
gives the same forces to round-off, ``physics/pressure_av_fused.py``).

Energies: kinetic energy of each phase, gravity's potential ``-sum m g(t) . x``
(reported as the work of ``body_force``), the linear EOS's compression energy ``sum m c^2
(ln r + 1/r - 1)``, ``r = rho / rho0 > 1`` (as ``tests/physics/test_hard_cases.energy``),
and the sphere's St. Venant-Kirchhoff energy (``elasticity_paper.elastic_energy``).
Closure: ``dKE = sum_p W_p + W_clamp`` (mean velocity: to round-off); with ``v_n`` the
difference is the integrator's ``1/2 dt^2 sum |F|^2 / m``, reported. A conservative pass
(pressure, elasticity) removes ``-(W_p + dU_p)``; a dissipative one removes ``-W_p``.

Reference: potential flow, ``a = (r - 1) / (r + 1/2) g(t)`` until a wake forms, and the
water's kinetic energy ``1/2 (1/2 rho_f V) U^2`` at the sphere's measured speed U.

Writes ``benchmarks/results/sinking_sphere.{md,json}`` (``--quick``: ``_quick``).
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

G = 9.81
RHO_F = 1000.0


# --------------------------------------------------------------------------- the case
def scene_dict(ratio=2.5, radius_d=4, d=0.01, alpha=0.05, E=1.0e6, ramp=0.05,
               end_time=0.2, width_r=6.5, fps=200.0, speed_factor=10.0, layout_ratio=None):
    """The sinking-sphere scene: the glass box's half width is ``width_r / 2`` R rounded up
    to whole spacings; the sphere's centre 2.5 R above the floor plus the fall potential
    flow gives in ``end_time`` at ``layout_ratio`` (default ``ratio``), its top at least
    1.5 R under the surface."""
    R = radius_d * d
    half = math.ceil(0.5 * width_r * R / d) * d
    lr = ratio if layout_ratio is None else layout_ratio
    a_pf = (lr - 1.0) / (lr + 0.5) * G
    fall = 0.5 * a_pf * max(end_time - 0.5 * ramp, 0.0) ** 2
    zc = math.ceil((2.5 * R + fall) / d) * d
    depth = math.ceil((zc + 2.5 * R) / d) * d
    top = depth + math.ceil(0.1 * depth / d) * d
    physics = {"pressure": {"eos": "linear", "speed_factor": speed_factor},
               "viscosity": {},
               "elasticity": {"kernel_correction": True}}
    if alpha > 0.0:
        physics["artificial_viscosity"] = {"alpha": alpha}
    return {
        "simulation": {"end_time": end_time, "fps": fps, "particle_spacing": d,
                       "gravity": [0.0, 0.0, -G], "gravity_ramp": ramp},
        "container": {"type": "box", "lower": [-half, -half, 0.0], "upper": [half, half, top]},
        "materials": [
            {"name": "water", "kind": "fluid", "density": RHO_F, "kinematic_viscosity": 1.0e-6},
            {"name": "sphere", "kind": "solid", "density": ratio * RHO_F,
             "kinematic_viscosity": 1.0e-6, "youngs_modulus": E, "poisson_ratio": 0.3}],
        "bodies": [
            {"name": "water", "material": "water", "shape": "box",
             "lower": [-half, -half, 0.0], "upper": [half, half, depth]},
            {"name": "sphere", "material": "sphere", "shape": "sphere",
             "center": [0.0, 0.0, zc], "radius": R}],
        "physics": physics,
    }


def build(data: dict, tmp: Path):
    import tomli_w

    from sphsolid import api

    p = tmp / "sinking_sphere.toml"
    p.write_text(tomli_w.dumps(data), encoding="utf-8")
    sim = api.simulation(p, fuse=False)  # pressure and AV apart
    return sim.scene, sim.asm, sim


# --------------------------------------------------------------------------- the budget
class Budget:
    """Wraps ``sim.step``: per step, each force pass's power on the sphere and the water."""

    def __init__(self, sim):
        from sphsolid.state import Kind

        self.sim = sim
        self.kind_solid = Kind.SOLID
        self.forces = [p for p in sim.passes if p.stage == "forces"]
        self.names = [p.name for p in self.forces]
        # work [J] per pass per phase, with v_n ("start") and with (v_n + v_n+1)/2 ("mean")
        self.work = {w: {n: {"sphere": 0.0, "water": 0.0} for n in self.names}
                     for w in ("start", "mean", "end")}
        self.clamp = {"sphere": 0.0, "water": 0.0}  # kinetic energy the wall clamp removed
        # the water's work with the mean velocity by region (disjoint, in this order):
        # within R + H of the sphere's centre, within H of a side wall or the floor, within
        # H of the initial surface, the rest
        self.regions = ("near_sphere", "near_walls", "near_surface", "bulk")
        self.region_work = {n: dict.fromkeys(self.regions, 0.0) for n in self.names}
        c = sim.scene.container
        self.lo = np.asarray(c.lower, dtype=float)
        self.hi = np.asarray(c.upper, dtype=float)
        self.H = float(sim.ctx.H)
        self.R = 0.0
        self.surface = 0.0
        self.integrator = 0.0  # sum of 1/2 dt^2 |F|^2 / m
        self.orig_step = sim.step
        sim.step = self.step

    def masks(self):
        s = self.sim.state
        solid = s.kind[s.moving] == self.kind_solid
        return solid, ~solid

    def region_of(self, x, solid):
        """Per moving particle, the index of its region in ``self.regions``."""
        H = self.H
        centre = x[solid].mean(axis=0)
        wall = np.minimum(np.minimum(x[:, 0] - self.lo[0], self.hi[0] - x[:, 0]),
                          np.minimum(x[:, 1] - self.lo[1], self.hi[1] - x[:, 1]))
        wall = np.minimum(wall, x[:, 2] - self.lo[2])
        out = np.full(x.shape[0], 3, dtype=np.int8)
        out[x[:, 2] > self.surface - H] = 2
        out[wall < H] = 1
        out[np.linalg.norm(x - centre, axis=1) < self.R + H] = 0
        return out

    def step(self):
        sim = self.sim
        ctx = sim.ctx
        s = ctx.state
        nb = s.n_boundary
        solid, water = self.masks()
        v0 = s.v[nb:].copy()
        x0 = s.x[nb:].copy()
        shares = []
        for p in sim.passes:
            if p.stage == "forces":
                before = np.zeros_like(s.force[nb:]) if p.name == "body_force" \
                    else s.force[nb:].copy()
                p.run(ctx)
                shares.append(s.force[nb:] - before)
            else:
                if p.name == "integrate":
                    f = s.force[nb:].copy()
                    m = s.mass[nb:]
                    v_free = v0 + ctx.dt * f / m[:, None]
                p.run(ctx)
        v1 = s.v[nb:]
        dt = ctx.dt
        # the mean velocity of the step before the wall clamp (v_free: v_n + dt F / m), so
        # that sum_p dF_p . vm dt is the kinetic energy the forces gave; the clamp's change
        # is counted apart
        vm = 0.5 * (v0 + v_free)
        region = self.region_of(x0, solid)
        for name, df in zip(self.names, shares):
            p0 = np.einsum("ij,ij->i", df, v0)
            pm = np.einsum("ij,ij->i", df, vm)
            p1 = np.einsum("ij,ij->i", df, v1)
            rw = self.region_work[name]
            for k, reg in enumerate(self.regions):
                rw[reg] += dt * float(pm[water & (region == k)].sum())
            for phase, mk in (("sphere", solid), ("water", water)):
                self.work["start"][name][phase] += dt * float(p0[mk].sum())
                self.work["mean"][name][phase] += dt * float(pm[mk].sum())
                self.work["end"][name][phase] += dt * float(p1[mk].sum())
        ke_free = 0.5 * m * np.einsum("ij,ij->i", v_free, v_free)
        ke_real = 0.5 * m * np.einsum("ij,ij->i", v1, v1)
        for phase, mk in (("sphere", solid), ("water", water)):
            self.clamp[phase] += float((ke_real - ke_free)[mk].sum())
        self.integrator += 0.5 * dt * dt * float((np.einsum("ij,ij->i", f, f) / m).sum())
        # the package's own bookkeeping of a step (clock, counters, dt statistics)
        if ctx.dt_limit == "frame":
            ctx.t = ctx.t_next_frame
        else:
            ctx.t += ctx.dt
        ctx.steps += 1
        st = sim.dt_stats
        st["min"] = min(st["min"], ctx.dt)
        st["max"] = max(st["max"], ctx.dt)
        st["sum"] += ctx.dt
        st["limits"][ctx.dt_limit] = st["limits"].get(ctx.dt_limit, 0) + 1


def energies(sim, solid, water) -> dict:
    """Kinetic, gravitational (with the full g), compression and elastic energy [J]."""
    from sphsolid.physics.elasticity_paper import elastic_energy

    s = sim.state
    m = s.mass[s.moving]
    v = s.v[s.moving]
    x = s.x[s.moving]
    ke = 0.5 * m * np.einsum("ij,ij->i", v, v)
    r = np.maximum(s.density[s.moving] / s.rest_density[s.moving], 1.0)
    u = m * sim.asm.c ** 2 * (np.log(r) + 1.0 / r - 1.0)
    out = {"ke_sphere": float(ke[solid].sum()), "ke_water": float(ke[water].sum()),
           "pe_sphere": float((m * x[:, 2])[solid].sum() * G),
           "pe_water": float((m * x[:, 2])[water].sum() * G),
           "u_eos_sphere": float(u[solid].sum()), "u_eos_water": float(u[water].sum()),
           "u_elastic": elastic_energy(sim.asm.rest, s.x, sim.asm.lame_lambda,
                                       sim.asm.lame_mu)}
    return out


def sphere_figures(sim, solid, R) -> dict:
    s = sim.state
    m = s.mass[s.moving][solid]
    x = s.x[s.moving][solid]
    v = s.v[s.moving][solid]
    M = m.sum()
    xc = (m[:, None] * x).sum(0) / M
    vc = (m[:, None] * v).sum(0) / M
    dx = x - xc
    cov = (m[:, None, None] * dx[:, :, None] * dx[:, None, :]).sum(0) / M
    semi = np.sqrt(5.0 * np.linalg.eigvalsh(cov))  # semi-axes of the uniform ellipsoid
    return {"z": float(xc[2]), "vz": float(vc[2]), "semi_min": float(semi.min()),
            "semi_max": float(semi.max()), "x": xc}


def g_of_t(t, ramp):
    if ramp > 0.0 and t < ramp:
        return G * 0.5 * (math.sin((-0.5 + t / ramp) * math.pi) + 1.0)
    return G


def run(ratio=2.5, radius_d=4, d=0.01, alpha=0.05, E=1.0e6, ramp=0.05, end_time=0.2,
        samples=None, fps=200.0, threads=None, progress=True, layout_ratio=None) -> dict:
    import numba

    if threads:
        numba.set_num_threads(threads)
    data = scene_dict(ratio, radius_d, d, alpha, E, ramp, end_time, fps=fps,
                      layout_ratio=layout_ratio)
    R = radius_d * d
    with tempfile.TemporaryDirectory() as tmp:
        scene, asm, sim = build(data, Path(tmp))
    budget = Budget(sim)
    budget.R = R
    budget.surface = data["bodies"][0]["upper"][2]
    s = sim.state
    solid, water = budget.masks()
    V = float((s.mass[s.moving][solid] / s.rest_density[s.moving][solid]).sum())
    m_added = 0.5 * RHO_F * V
    n_samples = samples or max(int(round(end_time * fps)), 1)
    times = [end_time * k / n_samples for k in range(n_samples + 1)]
    rows = []
    t_wall0 = time.perf_counter()

    def sample(t):
        solid, water = budget.masks()
        sph = sphere_figures(sim, solid, R)
        e = energies(sim, solid, water)
        x = s.x[s.moving][water]
        v = s.v[s.moving][water]
        mw = s.mass[s.moving][water]
        dist = np.linalg.norm(x - sph["x"], axis=1)
        kew = 0.5 * mw * np.einsum("ij,ij->i", v, v)
        row = {"t": t, "steps": sim.steps, **{k: sph[k] for k in ("z", "vz", "semi_min",
                                                                     "semi_max")},
               **e, "ke_water_far": float(kew[dist > 2.0 * R].sum()),
               "water_mean_vz": float((mw * v[:, 2]).sum() / mw.sum()),
               "water_ke_mean_motion": float(0.5 * mw.sum() * ((mw[:, None] * v).sum(0)
                                                              / mw.sum()) @ ((mw[:, None] * v)
                                                                             .sum(0) / mw.sum())),
               "work_start": {n: dict(w) for n, w in budget.work["start"].items()},
               "work_mean": {n: dict(w) for n, w in budget.work["mean"].items()},
               "work_end": {n: dict(w) for n, w in budget.work["end"].items()},
               "clamp": dict(budget.clamp), "integrator": budget.integrator,
               "region_work": {n: dict(w) for n, w in budget.region_work.items()},
               "ke_water_pf": m_added * 0.5 * sph["vz"] ** 2}
        rows.append(row)
        if progress:
            print(f"t={t:.3f} steps={sim.steps} z={sph['z']:.4f} vz={sph['vz']:.4f} "
                  f"KEs={e['ke_sphere']:.3e} KEw={e['ke_water']:.3e} "
                  f"KEw_pf={row['ke_water_pf']:.3e} wall={time.perf_counter() - t_wall0:.0f}s",
                  flush=True)

    sample(0.0)
    for t in times[1:]:
        sim.advance_to(t)
        sample(t)
    wall = time.perf_counter() - t_wall0
    # potential flow along the same clock: a(t) = k g(t), integrated on a fine grid
    k = (ratio - 1.0) / (ratio + 0.5)
    tf = np.linspace(0.0, end_time, 20001)
    af = np.array([k * g_of_t(t, ramp) for t in tf])
    uf = np.concatenate([[0.0], np.cumsum(0.5 * (af[1:] + af[:-1]) * np.diff(tf))])
    zf = np.concatenate([[0.0], np.cumsum(0.5 * (uf[1:] + uf[:-1]) * np.diff(tf))])
    for r in rows:
        r["vz_pf"] = -float(np.interp(r["t"], tf, uf))
        r["drop_pf"] = float(np.interp(r["t"], tf, zf))
        r["drop"] = rows[0]["z"] - r["z"]
    return {"case": {"ratio": ratio, "radius_d": radius_d, "d": d, "R": R, "alpha": alpha,
                     "E": E, "ramp": ramp, "end_time": end_time, "k_pf": k,
                     "sphere_volume": V, "added_mass": m_added,
                     "c": float(sim.asm.c), "container": data["container"],
                     "water_depth": data["bodies"][0]["upper"][2],
                     "sphere_center0": data["bodies"][1]["center"],
                     "n_sphere": int(solid.sum()), "n_water": int(water.sum()),
                     "n_boundary": int(s.n_boundary), "passes": sim.pass_names},
            "steps": sim.steps, "wall_s": wall, "rows": rows}


# --------------------------------------------------------------------------- summary
def summary(res: dict) -> dict:
    """The budget from the start to the end, and the sphere's acceleration after the ramp."""
    rows, case = res["rows"], res["case"]
    a, b = rows[0], rows[-1]
    d = {k: b[k] - a[k] for k in ("ke_sphere", "ke_water", "pe_sphere", "pe_water",
                                   "u_eos_sphere", "u_eos_water", "u_elastic")}
    names = list(b["work_start"])
    budget = []
    conservative = ("body_force", "pressure", "elastic_force")
    gain = 0.0  # the integrator's: conservative work with the mean velocity less with v_n+1
    for n in names:
        ws, wm, we = b["work_start"][n], b["work_mean"][n], b["work_end"][n]
        du = {"pressure": d["u_eos_sphere"] + d["u_eos_water"],
              "elastic_force": d["u_elastic"]}.get(n, 0.0)
        if n in conservative:
            gain += wm["sphere"] + wm["water"] - we["sphere"] - we["water"]
            removed = None if n == "body_force" else -(we["sphere"] + we["water"] + du)
        else:
            removed = -(wm["sphere"] + wm["water"])
        budget.append({"pass": n, "sphere": ws["sphere"], "water": ws["water"],
                       "sphere_mean_v": wm["sphere"], "water_mean_v": wm["water"],
                       "total": ws["sphere"] + ws["water"],
                       "total_mean_v": wm["sphere"] + wm["water"],
                       "total_end_v": we["sphere"] + we["water"], "dU": du,
                       "removed": removed})
    w_start = sum(r["total"] for r in budget)
    w_mean = sum(r["total_mean_v"] for r in budget)
    clamp = b["clamp"]["sphere"] + b["clamp"]["water"]
    dke = d["ke_sphere"] + d["ke_water"]
    w_g = next(r["total_end_v"] for r in budget if r["pass"] == "body_force")
    # acceleration after the ramp: least-squares slope of v_z over [ramp, end]
    t = np.array([r["t"] for r in rows])
    vz = np.array([r["vz"] for r in rows])
    after = t >= case["ramp"] - 1e-12
    slope = float(np.polyfit(t[after], vz[after], 1)[0]) if after.sum() >= 3 else math.nan
    # and the same over the first R/2 of travel (where the validation case of #23 looks)
    drop = np.array([r["drop"] for r in rows])
    half = drop <= 0.5 * case["R"]
    ramp_end = t >= case["ramp"] - 1e-12
    sel = half & ramp_end
    slope_half = float(np.polyfit(t[sel], vz[sel], 1)[0]) if sel.sum() >= 3 else math.nan
    kew = np.array([r["ke_water"] for r in rows])
    kepf = np.array([r["ke_water_pf"] for r in rows])
    late = t >= case["ramp"] - 1e-12
    ratio_ke = kew[late] / np.maximum(kepf[late], 1e-300)
    # the sphere's own budget: gravity's work on it, buoyancy (the hydrostatic part of the
    # pressure's work: -(rho_f / rho_s) W_g,sphere, both integrals of g(t) U), and the rest
    # of the fluid forces' work on it, against potential flow's 1/2 m_added U^2
    by = {r["pass"]: r for r in budget}
    # (all with the step's mean velocity, for which the sphere's own KE closes)
    wg_s = by["body_force"]["sphere_mean_v"]
    w_buoy = -wg_s / case["ratio"]
    w_net = wg_s + w_buoy
    fluid = [n for n in ("pressure", "artificial_viscosity", "viscosity") if n in by]
    w_dyn = {n: by[n]["sphere_mean_v"] - (w_buoy if n == "pressure" else 0.0) for n in fluid}
    ke_pf_w = b["ke_water_pf"]
    sphere = {"w_gravity": wg_s, "w_buoyancy": w_buoy, "w_net": w_net, "w_fluid": w_dyn,
              "w_elastic": by["elastic_force"]["sphere_mean_v"] if "elastic_force" in by
              else 0.0, "w_clamp": b["clamp"]["sphere"],
              "dke": d["ke_sphere"], "ke_water_pf_end": ke_pf_w,
              "drag_excess": w_net - d["ke_sphere"] - ke_pf_w,
              "pressure_excess": -w_dyn.get("pressure", 0.0) - ke_pf_w}
    # the excess resistance as a drag coefficient, per interval after the ramp: the
    # sphere's dynamic fluid work less potential flow's added-mass energy change
    wins = []
    for r0, r1 in zip(rows[:-1], rows[1:]):
        if r0["t"] < case["ramp"] - 1e-12:
            continue

        def dyn(r):
            wg = r["work_mean"]["body_force"]["sphere"]
            return (sum(r["work_mean"][n]["sphere"] for n in fluid) + wg / case["ratio"]
                    + r["ke_water_pf"])
        u = -0.5 * (r0["vz"] + r1["vz"])
        fd = -(dyn(r1) - dyn(r0)) / max(u * (r1["t"] - r0["t"]), 1e-300)
        area = math.pi * case["R"] ** 2
        wins.append({"t": 0.5 * (r0["t"] + r1["t"]), "U": u, "F_excess": fd,
                     "Cd_excess": fd / (0.5 * RHO_F * u * u * area) if u > 0 else math.nan})
    sphere["windows"] = wins
    return {"delta": d, "budget": budget, "sphere": sphere, "work_start": w_start,
            "work_mean": w_mean,
            "clamp": clamp, "dke": dke, "integrator": b["integrator"], "gain": gain,
            "closure_start": dke - w_start - clamp, "closure_mean": dke - w_mean - clamp,
            "w_gravity": w_g, "a_over_g_after_ramp": -slope / G,
            "a_over_g_half_radius": -slope_half / G, "a_over_g_pf": case["k_pf"],
            "ke_water_over_pf_min": float(ratio_ke.min()) if len(ratio_ke) else math.nan,
            "ke_water_over_pf_max": float(ratio_ke.max()) if len(ratio_ke) else math.nan,
            "ke_water_over_pf_end": float(ratio_ke[-1]) if len(ratio_ke) else math.nan}


def render(res: dict) -> str:
    case, sm = res["case"], res["summary"]
    args = res["argv"]
    lines = ["# Sinking sphere: energy budget", "",
             f"`python benchmarks/sinking_sphere.py {' '.join(args)}`".replace(" `", "`"), "",
             f"A sphere of density ratio {case['ratio']}, R = {case['radius_d']} d, d = "
             f"{case['d']} m ({case['n_sphere']} particles; {case['n_water']} water, "
             f"{case['n_boundary']} wall), E = {case['E']:.3g} Pa, released at rest in still "
             f"water {case['water_depth']:.2f} m deep in a glass box "
             f"{2 * case['container']['upper'][0]:.2f} m wide, gravity ramped over "
             f"{case['ramp']} s; alpha = {case['alpha']}, c = {case['c']:.1f} m/s; passes "
             f"{', '.join(case['passes'])}. {res['steps']} steps to t = {case['end_time']} s "
             f"in {res['wall_s']:.0f} s wall.", "",
             "## The sphere against potential flow", "",
             f"Potential flow: a = (r - 1)/(r + 1/2) g = {sm['a_over_g_pf']:.3f} g. Measured "
             f"(least-squares slope of the sphere's mean v_z from the end of the ramp): "
             f"{sm['a_over_g_after_ramp']:.3f} g to t = {case['end_time']} s, "
             + (f"{sm['a_over_g_half_radius']:.3f} g over its first R/2 of travel."
                if math.isfinite(sm["a_over_g_half_radius"])
                else "its first R/2 of travel ends within the ramp."), ""]
    rows = res["rows"]
    step = max(len(rows) // 10, 1)
    pick = rows[::step] + ([rows[-1]] if (len(rows) - 1) % step else [])
    tab = []
    prev = None
    for r in pick:
        a = ((r["vz"] - prev["vz"]) / (r["t"] - prev["t"]) / -G) if prev else math.nan
        tab.append([f"{r['t']:.3f}", f"{1e3 * r['drop']:.2f}", f"{1e3 * r['drop_pf']:.2f}",
                    f"{-r['vz']:.4f}", f"{-r['vz_pf']:.4f}", f"{a:.3f}" if prev else "",
                    f"{r['ke_water']:.3e}", f"{r['ke_water_pf']:.3e}",
                    f"{r['ke_water'] / r['ke_water_pf']:.1f}" if r["ke_water_pf"] > 0 else "",
                    f"{r['ke_water_far']:.3e}", f"{r['water_mean_vz']:+.4f}",
                    f"{1e3 * r['semi_min']:.2f}-{1e3 * r['semi_max']:.2f}"])
        prev = r
    lines += C.md_table(["t [s]", "drop [mm]", "drop PF [mm]", "U [m/s]", "U PF [m/s]",
                         "a/g (interval)", "KE water [J]", "KE water PF [J]", "ratio",
                         "KE water beyond 2R [J]", "water mean v_z [m/s]",
                         "semi-axes [mm]"], tab)
    lines += ["", "KE water PF: 1/2 (1/2 rho_f V) U^2 at the measured U. Potential flow puts "
              "1/8 of it beyond 2 R from the centre.", "",
              f"## Budget from t = 0 to {case['end_time']} s [J]", "",
              "Work W of each force pass with the velocity at the start of the step (v_n), "
              "and in total with the step's mean velocity and with v_n+1. A conservative pass "
              "(gravity, pressure, elasticity) moves the particles by dt v_n+1, so it removes "
              "-(W(v_n+1) + dU), dU the change of the energy it stores; a dissipative one "
              "removes -W(mean v), the kinetic energy it takes.", ""]
    tab = []
    for b in sm["budget"]:
        if b["pass"] == "elastic_stress":
            continue  # computes the stress; adds no force
        tab.append([b["pass"], f"{b['sphere']:+.4e}", f"{b['water']:+.4e}",
                    f"{b['total']:+.4e}", f"{b['total_mean_v']:+.4e}",
                    f"{b['total_end_v']:+.4e}", f"{b['dU']:+.4e}" if b["dU"] else "",
                    f"{b['removed']:+.4e}" if b["removed"] is not None else "",
                    f"{100 * b['removed'] / sm['w_gravity']:.1f}%" if b["removed"] is not None
                    and sm["w_gravity"] else ""])
    lines += C.md_table(["pass", "W(v_n) on sphere", "W(v_n) on water", "W(v_n)",
                         "W(mean v)", "W(v_n+1)", "dU", "removed", "of gravity's work"], tab)
    reg = res["rows"][-1]["region_work"]
    regions = list(next(iter(reg.values())))
    lines += ["", "The water's share by region, W(mean v) [J]: within R + H of the sphere's "
              "centre, within H of a side wall or the floor, within H of the initial surface, "
              "the rest (disjoint, in that order; H the support radius):", ""]
    lines += C.md_table(["pass"] + regions,
                        [[n] + [f"{reg[n][r]:+.4e}" for r in regions] for n in reg
                         if n != "elastic_stress" and n != "elastic_force"])
    d = sm["delta"]
    lines += ["", "Where gravity's work went:", ""]
    w = sm["w_gravity"]
    tab = [["work of gravity, W(v_n+1)", f"{w:.4e}", "100%"],
           ["added by the integrator: W(mean v) - W(v_n+1) of the conservative passes",
            f"{sm['gain']:.4e}", f"{100 * sm['gain'] / w:.1f}%"],
           ["KE of the sphere", f"{d['ke_sphere']:.4e}", f"{100 * d['ke_sphere'] / w:.1f}%"],
           ["KE of the water", f"{d['ke_water']:.4e}", f"{100 * d['ke_water'] / w:.1f}%"],
           ["compression energy (water)", f"{d['u_eos_water']:.4e}",
            f"{100 * d['u_eos_water'] / w:.1f}%"],
           ["compression energy (sphere)", f"{d['u_eos_sphere']:.4e}",
            f"{100 * d['u_eos_sphere'] / w:.1f}%"],
           ["elastic energy", f"{d['u_elastic']:.4e}", f"{100 * d['u_elastic'] / w:.1f}%"]]
    for b in sm["budget"]:
        if b["removed"] is not None and b["pass"] != "elastic_stress":
            tab.append([f"removed by {b['pass']}", f"{b['removed']:.4e}",
                        f"{100 * b['removed'] / w:.1f}%"])
    tab.append(["removed by the wall clamp", f"{-sm['clamp']:.4e}",
                f"{-100 * sm['clamp'] / w:.1f}%"])
    lines += C.md_table(["term", "J", "of gravity's work"], tab)
    sp = sm["sphere"]
    lines += ["", "## The sphere's own budget [J]", "",
              "With the step's mean velocity (the sphere's KE closes on these). "
              "Buoyancy is the hydrostatic part of the pressure's work on the sphere, "
              "-(rho_f / rho_s) x gravity's work on it; the fluid passes' rows are their work on "
              "the sphere less it. Potential flow: the net work goes into the sphere's KE and "
              "the water's 1/2 (1/2 rho_f V) U^2.", ""]
    tab = [["gravity on the sphere", f"{sp['w_gravity']:+.4e}"],
           ["buoyancy", f"{sp['w_buoyancy']:+.4e}"],
           ["net (gravity + buoyancy)", f"{sp['w_net']:+.4e}"]]
    tab += [[f"{n} on the sphere (less buoyancy)", f"{w:+.4e}"] for n, w in sp["w_fluid"].items()]
    tab += [["elastic_force on the sphere", f"{sp['w_elastic']:+.4e}"],
            ["wall clamp on the sphere", f"{sp['w_clamp']:+.4e}"],
            ["KE of the sphere", f"{sp['dke']:+.4e}"],
            ["water KE of potential flow at the final U", f"{sp['ke_water_pf_end']:+.4e}"],
            ["excess: net - KE sphere - water KE of potential flow",
             f"{sp['drag_excess']:+.4e}"],
            ["of it, by the pressure: -(pressure less buoyancy) - water KE of potential flow",
             f"{sp['pressure_excess']:+.4e}"]]
    lines += C.md_table(["term", "J"], tab)
    wl = sp["windows"]
    if wl:
        k = max(len(wl) // 8, 1)
        lines += ["", "The excess as a force on the sphere, per interval after the ramp "
                  "(F = -d(dynamic fluid work + potential flow's water KE)/dt / U; "
                  "C_d = F / (1/2 rho_f U^2 pi R^2)), the samples grouped into about 8 windows; "
                  "the sphere's speed oscillates, so a single window is noisy:", ""]
        win20 = []
        for j in range(0, len(wl) - k + 1, k):
            grp = wl[j:j + k]
            U = sum(x["U"] for x in grp) / len(grp)
            F = sum(x["F_excess"] for x in grp) / len(grp)
            win20.append([f"{grp[0]['t']:.3f}-{grp[-1]['t']:.3f}", f"{U:.3f}", f"{F:.4f}",
                          f"{F / (0.5 * RHO_F * U * U * math.pi * case['R'] ** 2):.2f}"])
        lines += C.md_table(["t [s]", "U [m/s]", "F excess [N]", "C_d excess"], win20)
    if "reference" in res:
        ref = res["reference_summary"]
        rows_m, rows_r = res["rows"][-1], res["reference"]["rows"][-1]
        lines += ["", "## The water's side, less the reference [J]", "",
                  "The reference is the same run with the sphere at the water's density (ratio 1: "
                  "it does not sink), in the same box, water and place: the water's settling "
                  "under the ramped gravity alone. The "
                  "difference is what the sinking adds (assuming the two superpose).", ""]

        def rem(sm_, n):
            return next((b["removed"] for b in sm_["budget"] if b["pass"] == n), 0.0) or 0.0
        terms = [("KE of the water", sm["delta"]["ke_water"], ref["delta"]["ke_water"]),
                 ("KE of the water beyond 2 R", rows_m["ke_water_far"], rows_r["ke_water_far"]),
                 ("compression energy (water)", sm["delta"]["u_eos_water"],
                  ref["delta"]["u_eos_water"]),
                 ("compression energy (sphere)", sm["delta"]["u_eos_sphere"],
                  ref["delta"]["u_eos_sphere"])]
        for n in ("pressure", "artificial_viscosity", "viscosity", "elastic_force"):
            terms.append((f"removed by {n}", rem(sm, n), rem(ref, n)))
        terms.append(("removed by the wall clamp", -sm["clamp"], -ref["clamp"]))
        terms.append(("work of gravity (all)", sm["w_gravity"], ref["w_gravity"]))
        tab = [[n, f"{a:+.4e}", f"{b:+.4e}", f"{a - b:+.4e}"] for n, a, b in terms]
        lines += C.md_table(["term", "sinking", "reference", "difference"], tab)
    closes = (d["ke_sphere"] + d["ke_water"] + d["u_eos_sphere"] + d["u_eos_water"]
              + d["u_elastic"] + sum(b["removed"] or 0.0 for b in sm["budget"]) - sm["clamp"]
              - w - sm["gain"])
    lines += ["", "The terms close by construction but for the kinetic energy's residual "
              f"(below): their sum less gravity's work and the integrator's is {closes:+.2e} J.",
              f"Kinetic energy: dKE - sum W(mean v) - W_clamp = {sm['closure_mean']:+.3e} J "
              "(round-off); "
              f"with v_n, dKE - sum W(v_n) - W_clamp = {sm['closure_start']:+.3e} J, "
              f"the integrator's 1/2 dt^2 sum |F|^2/m = {sm['integrator']:.3e} J.",
              f"Gravity's work against the drop of the potential: "
              f"{w:.4e} J against {-(d['pe_sphere'] + d['pe_water']):.4e} J (with g ramped, "
              "the work is less than the drop at full g).",
              f"Water KE over potential flow's after the ramp: {sm['ke_water_over_pf_min']:.1f}"
              f" to {sm['ke_water_over_pf_max']:.1f} (end {sm['ke_water_over_pf_end']:.1f}).",
              ""]
    lines += C.machine_md(res["machine"])
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ratio", type=float, default=2.5,
                    help="sphere / water density (1.5, 2.5, 5, 10)")
    ap.add_argument("--radius-d", type=int, default=4, help="R in spacings")
    ap.add_argument("--d", type=float, default=0.01, help="particle spacing [m]")
    ap.add_argument("--alpha", type=float, default=0.05, help="artificial viscosity alpha")
    ap.add_argument("--E", type=float, default=1.0e6, help="sphere's Young's modulus [Pa]")
    ap.add_argument("--ramp", type=float, default=0.05, help="gravity ramp [s]")
    ap.add_argument("--end-time", type=float, default=0.2)
    ap.add_argument("--fps", type=float, default=200.0, help="samples per simulated second")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-reference", action="store_true",
                    help="skip the reference run (the sphere at ratio 1)")
    ap.add_argument("--quick", action="store_true", help="smoke: d = 2 cm, R = 2 d, 0.04 s")
    ap.add_argument("--name", help="results name (default sinking_sphere[_quick])")
    ap.add_argument("--out", help="results folder (default benchmarks/results)")
    args = ap.parse_args(argv)
    if args.quick:
        args.d, args.radius_d, args.end_time, args.ramp, args.fps = 0.02, 2, 0.04, 0.02, 200.0
    info = C.machine_info(args.threads)
    res = run(args.ratio, args.radius_d, args.d, args.alpha, args.E, args.ramp,
              args.end_time, fps=args.fps, threads=args.threads)
    res["argv"] = list(argv if argv is not None else sys.argv[1:])
    res["summary"] = summary(res)
    if not args.no_reference:
        ref = run(1.0, args.radius_d, args.d, args.alpha, args.E, args.ramp, args.end_time,
                  fps=args.fps, threads=args.threads, layout_ratio=args.ratio)
        res["reference"] = ref
        res["reference_summary"] = summary(ref)
    return C.publish(res, info, render, "sinking_sphere", args.quick, args.name, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
