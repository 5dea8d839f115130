"""The added-mass acceleration of a sphere released in still water, by formulation: the
sphere's acceleration over its first R/2 of travel against potential flow's
``(r - 1) / (r + 1/2) g``, at density ratios r = 1.5, 2.5, 5 and 10.

    python benchmarks/added_mass.py              # every formulation and ratio, R = 6 d
    python benchmarks/added_mass.py --quick      # R = 4 d, ratio 2.5 (a smoke run)

The case is ``sinking_sphere.scene_dict``'s (a near-rigid sphere, E = 1e6 Pa, released at
rest inside still water in a glass box 6.5 R wide, d = 1 cm, gravity ramped over 0.05 s),
run with the plain step, its mean velocity sampled every 5 ms; the acceleration is the
least-squares slope of that velocity from the end of the ramp to the sample where it has
fallen R/2. Formulations:

- ``paper``: the shipped WCSPH (pressure clamped at zero, artificial viscosity 0.05), with
  the water's free surface under the box's lid, as ``sinking_sphere.py`` runs it;
- ``paper, filled``: the same in a box the water fills to its lid (no free surface);
- ``transport velocity, filled``: ``[physics.transport_velocity]`` (Adami et al. 2013) with
  signed pressure, in the filled box: the formulation is for flows without a free surface.

For each: a/g, its error against potential flow, the steps and the wall seconds per
simulated second. Writes ``benchmarks/results/added_mass.{md,json}``.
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
import sinking_sphere as S  # noqa: E402

RATIOS = (1.5, 2.5, 5.0, 10.0)
#: name -> the keywords of :func:`release` that make it
FORMULATIONS = {
    "paper": dict(filled=False, transport=False),
    "paper, filled": dict(filled=True, transport=False),
    "transport velocity, filled": dict(filled=True, transport=True),
    "delta-SPH": dict(filled=False, transport=False, delta_sph=True),
    "delta-SPH, filled": dict(filled=True, transport=False, delta_sph=True),
}


def potential_flow(ratio: float) -> float:
    """a / g of a sphere released from rest in an ideal fluid (added mass 1/2)."""
    return (ratio - 1.0) / (ratio + 0.5)


def release(ratio=2.5, radius_d=6, d=0.01, filled=True, transport=True, end_time=None,
            sample=0.005, negative_pressure=None, delta_sph=False, alpha=None, shifting=None, support_ratio=None) -> dict:
    """One release: the sphere's mean velocity every ``sample`` s and a/g over its first
    R/2 of travel after the ramp. ``negative_pressure``: ``"clamp"`` or ``"allow"``
    (default: signed with the transport velocity, the shipped clamp without), for the
    control runs of docs/validation.md (Added mass by formulation). ``delta_sph``: the
    continuity density with delta-SPH diffusion (``[physics.delta_sph]``) and signed
    pressure. ``alpha``: the artificial viscosity (default: the case's 0.05)."""
    import tomli_w

    from sphsolid import api

    ramp = 0.05
    R = radius_d * d
    a_pf = potential_flow(ratio)
    if end_time is None:  # until potential flow has dropped it R, ramp included
        end_time = ramp + math.sqrt(2.0 * R / (a_pf * S.G)) + 0.01
        end_time = math.ceil(end_time / sample) * sample
    data = S.scene_dict(ratio=ratio, radius_d=radius_d, d=d, end_time=end_time, ramp=ramp,
                        fps=1.0 / sample)
    if filled:  # the lid where the water's top is: no free surface
        data["container"]["upper"][2] = data["bodies"][0]["upper"][2]
    if transport:
        data["physics"]["transport_velocity"] = {}
        data["physics"]["pressure"]["negative_pressure"] = "allow"
    if delta_sph:
        data["physics"]["delta_sph"] = {}
        data["physics"]["pressure"]["negative_pressure"] = "allow"
    if negative_pressure is not None:
        data["physics"]["pressure"]["negative_pressure"] = negative_pressure
    if alpha is not None:
        data["physics"]["artificial_viscosity"]["alpha"] = alpha
    if support_ratio is not None:
        data["simulation"]["support_ratio"] = support_ratio
    if shifting is not None:
        data["physics"]["particle_shifting"] = shifting
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "added_mass.toml"
        p.write_text(tomli_w.dumps(data), encoding="utf-8")
        sim = api.simulation(p)
    s = sim.state
    m = s.moving
    solid = s.kind[m] == 1
    z0 = float(data["bodies"][1]["center"][2])
    ts, drops, vz = [], [], []
    t0 = time.perf_counter()
    for k in range(1, int(round(end_time / sample)) + 1):
        sim.advance_to(k * sample)
        ts.append(k * sample)
        drops.append(z0 - float(s.x[m][solid, 2].mean()))
        vz.append(float(s.v[m][solid, 2].mean()))
    wall = time.perf_counter() - t0
    ts, drops, vz = np.array(ts), np.array(drops), np.array(vz)
    sel = (ts >= ramp - 1e-12) & (drops <= 0.5 * R)
    a = float(-np.polyfit(ts[sel], vz[sel], 1)[0]) / S.G if sel.sum() >= 3 else math.nan
    return {"ratio": ratio, "radius_d": radius_d, "d": d, "filled": filled,
            "transport_velocity": transport, "delta_sph": delta_sph, "end_time": end_time,
            "a_over_g": a, "a_over_g_pf": a_pf, "error": a / a_pf - 1.0,
            "samples_in_fit": int(sel.sum()), "steps": sim.steps, "wall_s": wall,
            "wall_per_sim_s": wall / end_time, "t": ts.tolist(), "vz": vz.tolist(),
            "drop": drops.tolist()}


def render(res: dict) -> str:
    L = ["# Added-mass acceleration of a released sphere, by formulation", "",
         f"`python benchmarks/added_mass.py` ({res['threads']} threads): R = "
         f"{res['radius_d']} d, d = 1 cm; a/g over the first R/2 of travel after the 0.05 s "
         f"ramp, against potential flow (r - 1)/(r + 1/2).", ""]
    rows = [[r["name"], r["ratio"], r["a_over_g"], r["a_over_g_pf"],
             f"{100 * r['error']:+.1f}%", r["samples_in_fit"], r["steps"],
             r["wall_per_sim_s"]] for r in res["runs"]]
    L += C.md_table(["formulation", "ratio", "a/g", "potential flow", "error",
                     "samples fitted", "steps", "wall s per simulated s"], rows)
    return "\n".join(L + [""] + C.machine_md(res["machine"]))


def main(argv=None) -> int:
    import numba

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--radius-d", type=int, default=6)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    numba.set_num_threads(a.threads)
    radius_d = 4 if a.quick else a.radius_d
    ratios = (2.5,) if a.quick else RATIOS
    info = C.machine_info(a.threads)
    runs = []
    for name, keys in FORMULATIONS.items():
        for r in ratios:
            res = release(ratio=r, radius_d=radius_d, **keys)
            res["name"] = name
            print(f"{name:28s} ratio {r:4g}: a/g {res['a_over_g']:.3f} (potential flow "
                  f"{res['a_over_g_pf']:.3f}, {100 * res['error']:+.1f}%), "
                  f"{res['wall_per_sim_s']:.0f} s wall per simulated s", flush=True)
            runs.append(res)
    out = {"threads": a.threads, "radius_d": radius_d, "runs": runs,
           "machine": C.finish_machine(info)}
    C.write_results("added_mass" + ("_quick" if a.quick else ""), out, render(out), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
