"""The water's velocity round a sinking sphere against potential flow's: where the flow
that the sphere drags along differs from an ideal fluid's.

    python benchmarks/sphere_flow.py                  # three formulations
    python benchmarks/sphere_flow.py --time 0.12      # another instant

The case is ``sinking_sphere.scene_dict``'s (ratio 2.5, R = 4 d, d = 1 cm, released at
rest, gravity ramped over 0.05 s). At the given time the water particles are binned by
their distance r from the sphere's centre (in R) and their direction from it: the equator
(|cos theta| < 0.3, theta from the direction of motion), ahead of the sphere (cos theta
> 0.8, below it) and behind (cos theta < -0.8). For each bin: the mean vertical velocity
and the mean radial velocity, over the sphere's velocity U, against potential flow's at the
same particles, ``u = U R^3 / (2 r^3) (3 (e . r^) r^ - e)`` for a sphere moving with U e.
At the equator potential flow moves the water against the sphere (``-U/2`` at its
surface); water that moves with it there is held to it. Writes
``benchmarks/results/sphere_flow.{md,json}``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402
import sinking_sphere as S  # noqa: E402

#: name -> (the scene's physics tables added or changed, water filling the box to its lid)
FORMULATIONS = {
    "paper": ({}, False),
    "delta-SPH": ({"delta_sph": {}, "pressure": {"negative_pressure": "allow"}}, False),
    "transport velocity, filled": ({"transport_velocity": {},
                                    "pressure": {"negative_pressure": "allow"}}, True),
}
SHELLS = ((1.0, 1.25), (1.25, 1.5), (1.5, 2.0), (2.0, 3.0))
SECTORS = {"equator": lambda c: np.abs(c) < 0.3, "ahead": lambda c: c > 0.8,
           "behind": lambda c: c < -0.8}


def flow(physics: dict, filled: bool = False, time_s: float = 0.12, radius_d: int = 4,
         d: float = 0.01) -> dict:
    """One run to ``time_s``: the binned velocities against potential flow's, and the rms
    speed of the water more than 3 R from the sphere (where potential flow's is below
    U / 54): the particles' own noise."""
    import tomli_w

    from sphsolid import api

    R = radius_d * d
    data = S.scene_dict(ratio=2.5, radius_d=radius_d, d=d, end_time=time_s, ramp=0.05)
    for table, keys in physics.items():
        data["physics"].setdefault(table, {}).update(keys)
    if filled:  # the lid where the water's top is: no free surface
        data["container"]["upper"][2] = data["bodies"][0]["upper"][2]
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "sphere_flow.toml"
        p.write_text(tomli_w.dumps(data), encoding="utf-8")
        sim = api.simulation(p)
    sim.advance_to(time_s)
    s = sim.state
    m = s.moving
    x, v = s.x[m], s.v[m]
    solid = s.kind[m] == 1
    centre = x[solid].mean(axis=0)
    U = float(v[solid, 2].mean())
    r = x[~solid] - centre
    rn = np.linalg.norm(r, axis=1)
    rh = r / rn[:, None]
    e = np.array([0.0, 0.0, 1.0])
    pf = (U * R ** 3 / (2.0 * rn ** 3))[:, None] * (3.0 * (rh @ e)[:, None] * rh - e)
    vw = v[~solid]
    cos = rh[:, 2] * np.sign(U)  # from the direction of motion
    rows = []
    for lo, hi in SHELLS:
        for name, sector in SECTORS.items():
            sel = (rn >= lo * R) & (rn < hi * R) & sector(cos)
            if not sel.any():
                continue
            rows.append({"r_lo": lo, "r_hi": hi, "sector": name, "particles": int(sel.sum()),
                         "vz_over_U": float(vw[sel, 2].mean() / U),
                         "vz_pf_over_U": float(pf[sel, 2].mean() / U),
                         "vr_over_U": float(np.mean(np.sum(vw[sel] * rh[sel], 1)) / U),
                         "vr_pf_over_U": float(np.mean(np.sum(pf[sel] * rh[sel], 1)) / U)})
    far = rn > 3.0 * R
    noise = float(np.sqrt(np.mean(np.sum(vw[far] ** 2, axis=1))))
    return {"time": time_s, "radius_d": radius_d, "d": d, "U": U, "bins": rows,
            "far_rms_speed": noise, "filled": filled}


def render(res: dict) -> str:
    L = ["# The water's flow round a sinking sphere against potential flow", "",
         f"`python benchmarks/sphere_flow.py --time {res['time']:g}` ({res['threads']} "
         f"threads): ratio 2.5, R = {res['radius_d']} d, d = 1 cm, at t = {res['time']:g} s. "
         "Velocities over the sphere's vertical velocity U: vz / U > 0 moves with the "
         "sphere, vr / U > 0 towards its centre (U < 0: it sinks). At the equator "
         "potential flow moves the water against the sphere, vz / U = -1/2 at its "
         "surface.", ""]
    for run in res["runs"]:
        L += [f"## {run['name']}: U = {run['U']:.3f} m/s", "",
              f"The water beyond 3 R moves at {run['far_rms_speed']:.3f} m/s rms "
              f"({run['far_rms_speed'] / abs(run['U']):.2f} |U|).", ""]
        rows = [[f"{b['r_lo']:g}-{b['r_hi']:g}", b["sector"], b["particles"],
                 f"{b['vz_over_U']:+.3f}", f"{b['vz_pf_over_U']:+.3f}",
                 f"{b['vr_over_U']:+.3f}", f"{b['vr_pf_over_U']:+.3f}"]
                for b in run["bins"]]
        L += C.md_table(["r / R", "where", "particles", "vz / U", "potential flow",
                         "vr / U", "potential flow"], rows) + [""]
    return "\n".join(L + C.machine_md(res["machine"]))


def main(argv=None) -> int:
    import numba

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--time", type=float, default=0.12)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    numba.set_num_threads(a.threads)
    info = C.machine_info(a.threads)
    runs = []
    for name, (physics, filled) in FORMULATIONS.items():
        res = flow(physics, filled, a.time)
        res["name"] = name
        eq = next(b for b in res["bins"] if b["sector"] == "equator")
        print(f"{name}: U = {res['U']:.3f} m/s; next to the equator vz/U {eq['vz_over_U']:+.3f} "
              f"(potential flow {eq['vz_pf_over_U']:+.3f}); beyond 3 R the water moves at "
              f"{res['far_rms_speed']:.3f} m/s rms", flush=True)
        runs.append(res)
    out = {"threads": a.threads, "time": a.time, "radius_d": runs[0]["radius_d"],
           "runs": runs, "machine": C.finish_machine(info)}
    C.write_results("sphere_flow", out, render(out), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
