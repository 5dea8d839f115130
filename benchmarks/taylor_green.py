"""The Taylor-Green vortex at Re = 100: how fast each formulation lets its kinetic energy
decay, against the analytic rate, and what that costs.

    python benchmarks/taylor_green.py              # every variant, 1 s, 2 threads
    python benchmarks/taylor_green.py --quick      # 0.3 s (a smoke run, not a result)

The flow, in a box of side L = 1 m periodic on all three axes, quasi-2D (8 particles deep
in z): ``u = U sin(kx) cos(ky)``, ``v = -U cos(kx) sin(ky)``, k = 2 pi / L, U = 1 m/s,
nu = U L / Re = 0.01 m^2/s. Its kinetic energy decays as ``exp(-4 nu k^2 t)`` (rate
1.579 1/s). The particles start on the lattice with that velocity and zero pressure (the
number density of Eq. (5) is a function of the positions alone, so the analytic pressure
cannot be imposed); the acoustic transient that follows (period about L / c = 0.1 s)
makes the energy oscillate about its decay, so the rate is the least-squares slope of
log E over t in [0.2 s, end], a window of several acoustic periods.

Variants: the paper's WCSPH with its default negative-pressure clamp, with signed pressure
(``negative_pressure = "allow"``), with the transport-velocity formulation (Adami et
al. 2013, ``[physics.transport_velocity]``) and with the continuity density of delta-SPH
(``[physics.delta_sph]``, signed pressure), each at H = 2 d (the paper's) and 3 d,
d = L / 40, c = 10 U. For each: the rate against the analytic one, the wall seconds per
simulated second and the steps.

Writes ``benchmarks/results/taylor_green.{md,json}``.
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

L = 1.0       # m
U = 1.0       # m/s
RE = 100.0
RHO = 1000.0  # kg/m^3

SCENE = """\
[simulation]
end_time = {end_time}
fps = 50
particle_spacing = {d}
support_ratio = {support_ratio}
gravity = [0.0, 0.0, 0.0]

[container]
type = "none"
lower = [0.0, 0.0, 0.0]
upper = [{L}, {L}, {depth}]
periodic = ["x", "y", "z"]

[[materials]]
name = "water"
kind = "fluid"
density = {rho}
kinematic_viscosity = {nu}

[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [{L}, {L}, {depth}]

[physics.pressure]
speed_of_sound = {c}
negative_pressure = "{negative}"

[physics.viscosity]
{extra}
"""

#: name -> (negative_pressure, the formulation's scene table or "")
FORMULATIONS = {"paper (clamp)": ("clamp", ""), "paper (allow)": ("allow", ""),
                "transport velocity": ("allow", "[physics.transport_velocity]"),
                "delta-SPH": ("allow", "[physics.delta_sph]")}


def analytic_rate(nu: float = U * L / RE) -> float:
    """The kinetic energy's decay rate [1/s]: ``4 nu k^2``."""
    k = 2.0 * math.pi / L
    return 4.0 * nu * k * k


def simulate(per_L: int = 40, support_ratio: float = 3.0, negative: str = "allow",
             transport: bool = True, end_time: float = 1.0, nu: float = U * L / RE,
             sample: float = 0.02, fit_from: float = 0.2, table: str = None) -> dict:
    """One run: the kinetic energy every ``sample`` s and the fitted decay rate.
    ``table``: the formulation's scene table (default: the transport velocity's where
    ``transport``, none otherwise)."""
    from sphsolid import api

    d = L / per_L
    layers = 8
    text = SCENE.format(end_time=end_time, d=d, support_ratio=support_ratio, L=L,
                        depth=layers * d, rho=RHO, nu=nu, c=10.0 * U, negative=negative,
                        extra=table if table is not None else
                        ("[physics.transport_velocity]" if transport else ""))
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "taylor_green.toml"
        p.write_text(text)
        sim = api.simulation(p)
    s = sim.state
    m = s.moving
    k = 2.0 * math.pi / L
    x = s.x[m]
    s.v[m, 0] = U * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
    s.v[m, 1] = -U * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])

    def energy():
        return 0.5 * float(np.dot(s.mass[m], np.einsum("ij,ij->i", s.v[m], s.v[m])))

    ts, es = [0.0], [energy()]
    sim.t_next_frame = 0.0
    t0 = time.perf_counter()
    n = int(round(end_time / sample))
    for i in range(1, n + 1):
        sim.advance_to(i * sample)
        ts.append(i * sample)
        es.append(energy())
        if not math.isfinite(es[-1]):
            break
    wall = time.perf_counter() - t0
    ts, es = np.array(ts), np.array(es)
    sel = (ts >= fit_from) & np.isfinite(es) & (es > 0)
    rate = float(-np.polyfit(ts[sel], np.log(es[sel]), 1)[0]) if sel.sum() > 2 else math.nan
    ref = analytic_rate(nu)
    return {"per_L": per_L, "support_ratio": support_ratio, "negative_pressure": negative,
            "transport_velocity": transport, "nu": nu, "end_time": end_time,
            "particles": int(s.n - s.n_boundary), "steps": sim.steps, "wall_s": wall,
            "wall_per_sim_s": wall / end_time, "rate": rate, "analytic_rate": ref,
            "rate_ratio": rate / ref, "t": ts.tolist(), "energy": es.tolist(),
            "density_range": [float(s.density[m].min()), float(s.density[m].max())]}


def render(res: dict) -> str:
    L_ = ["# Taylor-Green vortex, Re = 100: kinetic-energy decay rate", "",
          f"`python benchmarks/taylor_green.py` ({res['threads']} threads). Box 1 m periodic "
          f"on x, y, z, 8 particles deep, U = 1 m/s, nu = 0.01 m^2/s, c = 10 m/s, "
          f"d = L/40, {res['end_time']:g} s; rate: slope of log E over t >= 0.2 s; "
          f"analytic 4 nu k^2 = {analytic_rate():.4f} 1/s.", ""]
    rows = [[r["name"], r["support_ratio"], r["particles"], r["rate"], r["rate_ratio"],
             f"{100 * (r['rate_ratio'] - 1):+.1f}%", r["steps"], r["wall_per_sim_s"],
             f"{r['density_range'][0]:.1f} - {r['density_range'][1]:.1f}"]
            for r in res["runs"]]
    L_ += C.md_table(["formulation", "H / d", "particles", "rate [1/s]", "rate / analytic",
                      "error", "steps", "wall s per simulated s", "density at end [kg/m^3]"],
                     rows)
    L_ += [""] + C.machine_md(res["machine"])
    return "\n".join(L_)


def main(argv=None) -> int:
    import numba

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--end-time", type=float, default=1.0)
    ap.add_argument("--quick", action="store_true", help="0.3 s only")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    numba.set_num_threads(a.threads)
    end = 0.3 if a.quick else a.end_time
    info = C.machine_info(a.threads)
    runs = []
    for sr in (2.0, 3.0):
        for name, (neg, table) in FORMULATIONS.items():
            r = simulate(support_ratio=sr, negative=neg, transport="transport" in table,
                         end_time=end, table=table)
            r["name"] = name
            print(f"{name:20s} H={sr:g}d rate {r['rate']:.4f} ({r['rate_ratio']:.3f} of "
                  f"analytic), {r['wall_per_sim_s']:.1f} s wall per simulated s", flush=True)
            runs.append(r)
    res = {"threads": a.threads, "end_time": end, "runs": runs,
           "machine": C.finish_machine(info)}
    C.write_results("taylor_green", res, render(res), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
