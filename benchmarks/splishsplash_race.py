"""sphsolid against SPlisHSPlasH on the same dam break, same machine, same run.

    python benchmarks/splishsplash_race.py            # full: scenes/dam_break.toml, 1 s, 3 repeats
    python benchmarks/splishsplash_race.py --quick    # seconds-long smoke run (d = 4 cm, 0.05 s)

The peer is SPlisHSPlasH (PyPI ``pysplishsplash``, the ``bench`` extra). Its import crashes
unless the system ``libGLdispatch.so.0`` (Debian ``libgl1``) is preloaded, so every solver
runs in its own subprocess: sphsolid with the same Python, SPlisHSPlasH with
``LD_PRELOAD`` set to the library found by ``ldconfig -p``. A missing peer (package or
library) is reported as missing, with the reason; nothing is faked.

Same problem on both sides, built from ``scenes/dam_break.toml`` (and ``--set`` overrides):

* particle radius r = d/2, kernel support 4r = 2d (cubic spline on both sides);
* the same glass box and water column; SPlisHSPlasH's axes are y-up, so (x, y, z) here is
  (x, z, y) there. Its fluid block is placed so that its particles sit exactly on
  sphsolid's lattice (count checked). Its walls are one layer of Akinci particles on the
  box surface (``boundaryHandlingMethod`` 0, like for like). With that surface 2r from the
  first fluid layer (where sphsolid's first wall layer is) SPlisHSPlasH starts 6% over-dense
  on the floor and 16% in the corners (measured) and throws a spray ahead of the front; at
  2.5r (``--wall-gap``, the default) nothing starts over-dense, and the box is 0.5r = d/4
  wider on each side than sphsolid's;
* the same equation of state: SPlisHSPlasH's WCSPH ``P = B((rho/rho0)^gamma - 1)`` with
  gamma = 1 and B = rho0 c^2 is sphsolid's linear ``P = c^2 (rho - rho0)``, both clamped at
  P >= 0, with sphsolid's speed of sound c (speed_factor x sqrt(2 g H_water));
* the same acoustic time step: SPlisHSPlasH's CFL rule looks only at particle speed, so its
  step is capped at ``cflMaxTimeStepSize = cfl h / c`` (sphsolid: cfl h / (c + v_max));
* viscosity: sphsolid runs Eq. (7) with nu = 1e-6 plus Monaghan artificial viscosity
  (alpha, nu_eff = alpha h c / 10); SPlisHSPlasH runs its "standard" viscosity with the
  sum of the two as its kinematic coefficient;
* exporters off on both sides, ``--threads`` threads on both (Numba threads;
  ``OMP_NUM_THREADS`` for SPlisHSPlasH).

Only the stepping is timed (not set-up, not the first step, which holds Numba's cache load
and SPlisHSPlasH's deferred initialisation); steps are counted. The repeats are
interleaved (sphsolid, peer, sphsolid, peer, ...) and the ratio is taken in each repeat,
then the median. Both DFSPHs (sphsolid's ``physics.pressure.model = "dfsph"`` and
SPlisHSPlasH's) run the same scene at the same density tolerance (0.01%, SPlisHSPlasH's
``maxError`` in per cent), iteration cap (100) and step (0.4 d / v_max, SPlisHSPlasH's
``cflFactor`` 1, both capped at 5 ms), compared in seconds per frame; their divergence
tolerances are each code's default (SPlisHSPlasH's 0.1% signed mean, sphsolid's 0.01%
mean magnitude).

Writes ``benchmarks/results/splishsplash_race.{md,json}``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

SCENE = C.SCENES / "dam_break.toml"


# --------------------------------------------------------------------------------------
# problem description shared by both workers (plain numbers, JSON-serialisable)
# --------------------------------------------------------------------------------------
def describe(overrides, end_time) -> dict:
    from sphsolid import api

    sets = list(overrides) + ([f"simulation.end_time={end_time}"] if end_time else [])
    sim = api.simulation(SCENE, sets)
    scene, asm = sim.scene, sim.asm
    assert scene.container.type == "box" and len(scene.bodies) == 1
    body = scene.bodies[0]
    mat = next(m for m in scene.materials if m.name == body.material)
    av = scene.physics.artificial_viscosity
    nu_art = av.alpha * asm.h * asm.c / 10.0 if av is not None else 0.0
    nu_phys = mat.kinematic_viscosity if scene.physics.viscosity is not None else 0.0
    st = asm.state
    return {
        "scene": str(SCENE.relative_to(C.ROOT)), "overrides": sets,
        "d": asm.d, "H": asm.H, "h": asm.h, "support_ratio": scene.simulation.support_ratio,
        "kernel": scene.simulation.kernel, "end_time": scene.simulation.end_time,
        "fps": scene.simulation.fps, "gravity": list(scene.simulation.gravity),
        "box_lower": list(scene.container.lower), "box_upper": list(scene.container.upper),
        "column_lower": list(body.lower), "column_upper": list(body.upper),
        "rho0": mat.density, "c": asm.c, "cfl": scene.simulation.time_step.cfl,
        "nu_physical": nu_phys, "nu_artificial": nu_art,
        "fluid_particles": st.n - st.n_boundary, "wall_particles": st.n_boundary,
    }


def frame_list(end_time: float, fps: float) -> list[float]:
    from sphsolid.simulation import frame_times

    return frame_times(end_time, fps)[1:]


# --------------------------------------------------------------------------------------
# workers (run in subprocesses)
# --------------------------------------------------------------------------------------
def worker_sphsolid(problem: dict, threads: int, method: str = "wcsph") -> dict:
    import numba

    from sphsolid import api

    numba.set_num_threads(threads)
    t_setup = time.perf_counter()
    extra = ['physics.pressure.model="dfsph"'] if method == "dfsph" else []
    sim = api.simulation(SCENE, problem["overrides"] + extra)
    scene = sim.scene
    setup = time.perf_counter() - t_setup
    s = sim.state
    d = problem["d"]
    frames = api.frame_times(scene)[1:]
    wall, first = 0.0, None
    rec = []
    for tf in frames:
        sim.t_next_frame = tf
        fw, fs = 0.0, 0
        while sim.t < tf:
            a = time.perf_counter()
            sim.step()
            dt = time.perf_counter() - a
            if first is None:
                first = dt
            else:
                fw += dt
                fs += 1
        wall += fw
        rec.append({"t": sim.t, "steps": fs, "wall_s": fw,
                    "front_m": float(s.x[s.moving, 0].max() + 0.5 * d)})
    steps = sim.steps - 1
    solves = {p.name: sum(p.iterations) / max(sim.steps, 1)
              for p in sim.passes if hasattr(p, "iterations")}
    return {"solver": f"sphsolid {method.upper()}", "threads": numba.get_num_threads(),
            "iterations_per_step": solves,
            "fluid_particles": s.n - s.n_boundary, "wall_particles": s.n_boundary,
            "setup_s": setup, "first_step_s": first, "steps_timed": steps, "wall_s": wall,
            "ms_per_step": 1e3 * wall / max(steps, 1), "simulated_s": sim.t,
            "passes": sim.pass_names,
            "s_per_pass": {k: v for k, v in sim.timers.items()}, "frames": rec,
            "front_m": rec[-1]["front_m"] if rec else None}


def splash_scene(problem: dict, method: str, models_dir: str) -> dict:
    """SPlisHSPlasH JSON scene of the problem (y up)."""
    r = 0.5 * problem["d"]
    gap = problem.get("splash_wall_gap_r", 2.5) * r  # fluid particle centre to wall surface

    def yup(v):
        return [v[0], v[2], v[1]]

    lo, hi = yup(problem["box_lower"]), yup(problem["box_upper"])
    # the first fluid layer sits r inside the container; the wall surface `gap` from it
    lo = [x + r - gap for x in lo]
    hi = [x - r + gap for x in hi]
    clo, chi = yup(problem["column_lower"]), yup(problem["column_upper"])
    g = yup(problem["gravity"])
    cfg = {
        "particleRadius": r, "sim2D": False, "gravitation": g,
        "numberOfStepsPerRenderUpdate": 1, "boundaryHandlingMethod": 0,
        "enablePartioExport": False, "enableVTKExport": False,
        "enableRigidBodyExport": False, "enableRigidBodyVTKExport": False,
        "enableStateExport": False, "stopAt": problem["end_time"],
        "dataExportFPS": problem["fps"], "cflMethod": 1, "cflMinTimeStepSize": 1e-7,
    }
    if method == "wcsph":
        cfg.update({"simulationMethod": 0, "cflFactor": 1.0,
                    "cflMaxTimeStepSize": problem["cfl"] * problem["h"] / problem["c"],
                    "timeStepSize": problem["cfl"] * problem["h"] / problem["c"],
                    "WCSPH": {"stiffness": problem["rho0"] * problem["c"] ** 2,
                              "exponent": 1.0}})
    else:  # SPlisHSPlasH's DFSPH at sphsolid's density tolerance, cap and flow CFL
        cfg.update({"simulationMethod": 4, "cflFactor": 1.0, "cflMaxTimeStepSize": 0.005,
                    "timeStepSize": 0.001, "maxError": 0.01, "maxIterations": 100,
                    "enableDivergenceSolver": True})
    nu = problem["nu_physical"] + problem["nu_artificial"]
    return {
        "Configuration": cfg,
        "Materials": [{"id": "Fluid", "density0": problem["rho0"], "viscosityMethod": 1,
                       "Standard viscosity": {"viscosity": nu, "viscosityBoundary": 0.0}}],
        "RigidBodies": [{
            "geometryFile": os.path.join(models_dir, "UnitBox.obj"),
            "translation": [0.5 * (a + b) for a, b in zip(lo, hi)],
            "scale": [b - a for a, b in zip(lo, hi)],
            "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0,
            "mapResolution": [20, 20, 20], "samplingMode": 0}],
        # SPlisHSPlasH fills a block with particles at start + 2r (i + 1): start r lower
        # and end r higher puts them on sphsolid's lattice lower + d (i + 1/2)
        "FluidBlocks": [{"id": "Fluid", "denseMode": 0, "start": [x - r for x in clo],
                         "end": [x + r for x in chi], "translation": [0, 0, 0],
                         "scale": [1, 1, 1]}],
    }


def _params(obj) -> dict:
    """Every parameter of a SPlisHSPlasH ParameterObject, by name (for the record)."""
    out = {}
    if obj is None:
        return out
    T = type(obj.getType(0)) if obj.numParameters() else None
    for i in range(obj.numParameters()):
        name, t = obj.getName(i), obj.getType(i)
        try:
            if t in (T.FLOAT, T.DOUBLE):
                out[name] = obj.getValueFloat(i)
            elif t == T.BOOL:
                out[name] = obj.getValueBool(i)
            elif t in (T.INT8, T.INT16, T.INT32, T.ENUM):
                out[name] = obj.getValueInt(i)
            elif t in (T.UINT8, T.UINT16, T.UINT32):
                out[name] = obj.getValueUInt(i)
            elif t == T.STRING:
                out[name] = obj.getValueString(i)
            elif t in (T.VEC_FLOAT, T.VEC_DOUBLE):
                out[name] = [float(x) for x in obj.getVec3ValueReal(i).ravel()]
        except Exception:  # noqa: BLE001 - a parameter this binding cannot read
            continue
    return out


def worker_splash(problem: dict, method: str, workdir: str) -> dict:
    import numpy as np
    import pysplishsplash as sph

    models = os.path.join(os.path.dirname(sys.executable), "data", "models")
    if not os.path.exists(os.path.join(models, "UnitBox.obj")):
        raise FileNotFoundError(f"SPlisHSPlasH's UnitBox.obj not under {models}")
    scene_file = os.path.join(workdir, f"dam_break_{method}.json")
    with open(scene_file, "w") as f:
        json.dump(splash_scene(problem, method, models), f, indent=1)
    t_setup = time.perf_counter()
    base = sph.Exec.SimulatorBase()
    base.init(useGui=False, outputDir=os.path.join(workdir, f"out_{method}"),
              sceneFile=scene_file, initialPause=False, stopAt=problem["end_time"],
              useCache=False)
    base.initSimulation()
    tm = sph.TimeManager.getCurrent()
    frames = frame_list(problem["end_time"], problem["fps"])
    r = 0.5 * problem["d"]
    state = {"frame": 0, "prev_end": None, "steps": 0, "wall": 0.0, "first": None,
             "fw": 0.0, "fs": 0}
    rec = []

    def front() -> float:
        sim = sph.Simulation.getCurrent()
        fm = sim.getFluidModel(0)
        n = fm.numActiveParticles()
        x = np.asarray(fm.getFieldBuffer("position"))[:n]
        return float(x[:, 0].max() + r)

    def on_step():
        now = time.perf_counter()
        if state["prev_end"] is None:
            state["first"] = now - state["t_run"]  # deferred init + first step
        else:
            dt = now - state["prev_end"]
            state["wall"] += dt
            state["steps"] += 1
            state["fw"] += dt
            state["fs"] += 1
        t = tm.getTime()
        k = state["frame"]
        if k < len(frames) and t >= frames[k] - 1e-7:
            rec.append({"t": t, "steps": state["fs"], "wall_s": state["fw"],
                        "front_m": front()})
            state["frame"] += 1
            state["fw"], state["fs"] = 0.0, 0
        state["prev_end"] = time.perf_counter()

    base.setTimeStepCB(on_step)
    setup = time.perf_counter() - t_setup
    state["t_run"] = time.perf_counter()
    base.runSimulation()
    sim = sph.Simulation.getCurrent()
    fm = sim.getFluidModel(0)
    n_fluid = fm.numActiveParticles()
    n_wall = sum(sim.getBoundaryModel(i).numberOfParticles()
                 for i in range(sim.numberOfBoundaryModels()))
    params = {"Simulation": _params(sim), "TimeStep": _params(sim.getTimeStep()),
              "Viscosity": _params(fm.getViscosityBase())}
    out = {"solver": f"SPlisHSPlasH {method.upper()}",
           "threads": int(os.environ.get("OMP_NUM_THREADS", "0")) or None,
           "fluid_particles": n_fluid, "wall_particles": n_wall, "setup_s": setup,
           "first_step_s": state["first"], "steps_timed": state["steps"],
           "wall_s": state["wall"], "ms_per_step": 1e3 * state["wall"] / max(state["steps"], 1),
           "simulated_s": tm.getTime(), "frames": rec, "front_m": front(),
           "parameters_read_back": params}
    base.cleanup()
    return out


# --------------------------------------------------------------------------------------
# driver
# --------------------------------------------------------------------------------------
def find_gldispatch() -> str | None:
    try:
        out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        out = None
    if out is not None:
        for line in out.stdout.splitlines():
            if "libGLdispatch.so.0" in line and "=>" in line and "x86-64" in line:
                return line.split("=>", 1)[1].strip()
        for line in out.stdout.splitlines():
            if "libGLdispatch.so.0" in line and "=>" in line:
                return line.split("=>", 1)[1].strip()
    for p in ("/lib/x86_64-linux-gnu/libGLdispatch.so.0",
              "/usr/lib/x86_64-linux-gnu/libGLdispatch.so.0",
              "/usr/lib64/libGLdispatch.so.0"):
        if os.path.exists(p):
            return p
    return None


def peer_status() -> dict:
    import importlib.util

    st = {"package": None, "version": None, "gldispatch": find_gldispatch(), "missing": None}
    spec = importlib.util.find_spec("pysplishsplash")
    if spec is None:
        st["missing"] = ("pysplishsplash is not installed "
                         "(pip install -e '.[bench]', or pip install pysplishsplash)")
        return st
    st["package"] = spec.origin
    try:
        from importlib.metadata import version

        st["version"] = version("pysplishsplash")
    except Exception:  # noqa: BLE001
        pass
    if st["gldispatch"] is None:
        st["missing"] = ("libGLdispatch.so.0 not found (Debian: apt-get install libgl1); "
                         "pysplishsplash crashes on import without it")
    return st


def run_worker(kind: str, problem: dict, threads: int, workdir: str, env_extra=None,
               timeout: float | None = None) -> dict:
    pfile = os.path.join(workdir, "problem.json")
    with open(pfile, "w") as f:
        json.dump(problem, f)
    rfile = os.path.join(workdir, f"result_{kind}.json")
    if os.path.exists(rfile):
        os.unlink(rfile)
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = str(threads)
    env["NUMBA_NUM_THREADS"] = str(max(threads, 1))
    env.update(env_extra or {})
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", kind, "--problem", pfile,
           "--result", rfile, "--threads", str(threads), "--workdir", workdir]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"solver": kind, "error": f"timed out after {timeout} s"}
    if p.returncode != 0 or not os.path.exists(rfile):
        tail = (p.stderr or p.stdout or "")[-1500:]
        return {"solver": kind, "error": f"exit code {p.returncode}", "output_tail": tail}
    with open(rfile) as f:
        res = json.load(f)
    res["process_wall_s"] = time.perf_counter() - t0
    return res


def summarise(runs: list[dict]) -> dict:
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return {"error": runs[0].get("error") if runs else "not run", "runs": runs}
    spf = []
    for r in ok:
        per_frame = r["wall_s"] / max(len(r["frames"]), 1) if r["frames"] else None
        spf.append(per_frame)
    return {
        "solver": ok[0]["solver"], "repeats_ok": len(ok), "repeats": len(runs),
        "fluid_particles": ok[0]["fluid_particles"], "wall_particles": ok[0]["wall_particles"],
        "ms_per_step_median": C.median([r["ms_per_step"] for r in ok]),
        "ms_per_step_all": [r["ms_per_step"] for r in ok],
        "steps_median": C.median([r["steps_timed"] for r in ok]),
        "wall_s_median": C.median([r["wall_s"] for r in ok]),
        "s_per_frame_median": C.median(spf),
        "us_per_particle_step_median": C.median(
            [1e3 * r["ms_per_step"] / r["fluid_particles"] for r in ok]),
        "front_m": ok[0]["front_m"], "simulated_s": ok[0]["simulated_s"],
    }


def render(res: dict) -> str:
    p = res["problem"]
    L = ["# sphsolid vs SPlisHSPlasH: the dam break, same machine, same run", ""]
    L += C.machine_md(res["machine"]) + [""]
    L += [f"Problem: `{p['scene']}` with {p['overrides']}: d = {p['d']:g} m (r = {p['d'] / 2:g} m),"
          f" support {p['H']:g} m, c = {p['c']:.3g} m/s, {p['end_time']:g} s simulated at "
          f"{p['fps']:g} fps, {res['threads']} threads each. Only stepping is timed; "
          f"{res['repeats']} interleaved repeats, medians.", ""]
    peer = res["peer"]
    if peer.get("missing"):
        L += [f"**SPlisHSPlasH: missing** — {peer['missing']}. Only sphsolid was timed.", ""]
    else:
        L += [f"SPlisHSPlasH {peer.get('version')} (`pysplishsplash`), run with "
              f"LD_PRELOAD={peer['gldispatch']}.", ""]
    rows = []
    for key in ("sphsolid", "splash_wcsph", "sphsolid_dfsph", "splash_dfsph"):
        s = res["summary"].get(key)
        if s is None:
            continue
        if "error" in s:
            rows.append([key, "error: " + str(s["error"]), None, None, None, None, None, None])
            continue
        rows.append([s["solver"], f"{s['fluid_particles']:,}", f"{s['wall_particles']:,}",
                     s["ms_per_step_median"], s["us_per_particle_step_median"],
                     s["steps_median"], s["s_per_frame_median"], s["front_m"]])
    L += C.md_table(["solver", "fluid particles", "wall particles", "ms per step",
                     "µs per fluid particle-step", "steps", "s per frame",
                     f"front at t = {p['end_time']:g} s [m]"], rows)
    ratio = res.get("ratio")
    if ratio and ratio.get("ms_per_step_median"):
        L += ["", f"**sphsolid / SPlisHSPlasH WCSPH, ms per step: {ratio['ms_per_step_median']:.2f}x**"
                  f" (per repeat: {', '.join(f'{x:.2f}' for x in ratio['ms_per_step_per_repeat'])});"
                  f" total stepping time: {ratio['wall_median']:.2f}x; steps: "
                  f"{ratio['steps_median']:.2f}x."]
    if ratio and ratio.get("dfsph_s_per_frame_median"):
        L += ["", f"**sphsolid DFSPH / SPlisHSPlasH DFSPH, s per frame: "
                  f"{ratio['dfsph_s_per_frame_median']:.2f}x** (per repeat: "
                  f"{', '.join(f'{x:.2f}' for x in ratio['dfsph_s_per_frame_per_repeat'])}); "
                  f"both at a density tolerance of 0.01% and a step of 0.4 d / v_max "
                  f"(SPlisHSPlasH's CFL factor 1) capped at 5 ms."]
    elif res["summary"].get("splash_dfsph") and "error" not in res["summary"]["splash_dfsph"]:
        s = res["summary"]["splash_dfsph"]
        L += ["", f"SPlisHSPlasH DFSPH (incompressible, its default tolerances and "
                  f"CFL): {s['s_per_frame_median']:.3g} s per frame, "
                  f"{s['steps_median']:.0f} steps in {p['end_time']:g} s."]
    L += ["", "Wall particles differ by design: sphsolid puts 2 layers of Akinci particles "
              "outside the box, SPlisHSPlasH one layer on its surface. The front is the "
              "leading particle's far edge, a check that both ran the same flow."]
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--end-time", type=float, default=None,
                    help="simulated seconds (default: the scene's, 1 s)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a dam_break.toml key (both solvers follow it)")
    ap.add_argument("--no-dfsph", action="store_true", help="skip both DFSPH runs")
    ap.add_argument("--wall-gap", type=float, default=2.5,
                    help="SPlisHSPlasH: first fluid layer to wall surface, in particle radii")
    ap.add_argument("--quick", action="store_true", help="smoke run: d = 4 cm, 0.05 s simulated")
    ap.add_argument("--timeout", type=float, default=None, help="seconds per worker process")
    ap.add_argument("--out", default=None)
    ap.add_argument("--name", default="splishsplash_race")
    # worker mode (internal)
    ap.add_argument("--worker", choices=["sphsolid", "sphsolid_dfsph", "splash_wcsph",
                                         "splash_dfsph"],
                    help=argparse.SUPPRESS)
    ap.add_argument("--problem", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    ap.add_argument("--workdir", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.worker:
        with open(args.problem) as f:
            problem = json.load(f)
        if args.worker.startswith("sphsolid"):
            res = worker_sphsolid(problem, args.threads,
                                  "dfsph" if args.worker.endswith("dfsph") else "wcsph")
        else:
            res = worker_splash(problem, args.worker.split("_")[1], args.workdir)
        with open(args.result, "w") as f:
            json.dump(res, f, indent=1)
        return 0

    if args.quick:
        args.set = args.set + ["simulation.particle_spacing=0.04"]
        args.end_time = args.end_time or 0.05
        if args.name == "splishsplash_race":
            args.name = "splishsplash_race_quick"
    info = C.machine_info(args.threads)
    problem = describe(args.set, args.end_time)
    problem["splash_wall_gap_r"] = args.wall_gap
    peer = peer_status()
    runs = {"sphsolid": [], "sphsolid_dfsph": [], "splash_wcsph": [], "splash_dfsph": []}
    with tempfile.TemporaryDirectory(prefix="sphsolid_race_") as wd:
        for rep in range(args.repeats):
            print(f"[race] repeat {rep + 1}/{args.repeats}: sphsolid", flush=True)
            runs["sphsolid"].append(run_worker("sphsolid", problem, args.threads, wd,
                                               timeout=args.timeout))
            if not args.no_dfsph:
                print(f"[race] repeat {rep + 1}/{args.repeats}: sphsolid DFSPH", flush=True)
                runs["sphsolid_dfsph"].append(run_worker("sphsolid_dfsph", problem,
                                                         args.threads, wd,
                                                         timeout=args.timeout))
            if peer["missing"]:
                continue
            pre = {"LD_PRELOAD": peer["gldispatch"]}
            print(f"[race] repeat {rep + 1}/{args.repeats}: SPlisHSPlasH WCSPH", flush=True)
            runs["splash_wcsph"].append(run_worker("splash_wcsph", problem, args.threads, wd,
                                                   pre, timeout=args.timeout))
            if not args.no_dfsph:
                print(f"[race] repeat {rep + 1}/{args.repeats}: SPlisHSPlasH DFSPH", flush=True)
                runs["splash_dfsph"].append(run_worker("splash_dfsph", problem, args.threads,
                                                       wd, pre, timeout=args.timeout))
    summary = {k: summarise(v) for k, v in runs.items() if v}
    if peer["missing"]:
        summary["splash_wcsph"] = {"error": "missing: " + peer["missing"]}
    ratio = None
    pairs = [(a, b) for a, b in zip(runs["sphsolid"], runs["splash_wcsph"])
             if "error" not in a and "error" not in b]
    if pairs:
        ratio = {"ms_per_step_per_repeat": [a["ms_per_step"] / b["ms_per_step"] for a, b in pairs],
                 "wall_per_repeat": [a["wall_s"] / b["wall_s"] for a, b in pairs],
                 "steps_per_repeat": [a["steps_timed"] / b["steps_timed"] for a, b in pairs]}
        ratio["ms_per_step_median"] = C.median(ratio["ms_per_step_per_repeat"])
        ratio["wall_median"] = C.median(ratio["wall_per_repeat"])
        ratio["steps_median"] = C.median(ratio["steps_per_repeat"])
        # the peer must have simulated the same particles
        nf = pairs[0][1]["fluid_particles"]
        if nf != problem["fluid_particles"]:
            ratio["warning"] = (f"SPlisHSPlasH has {nf} fluid particles, sphsolid "
                                f"{problem['fluid_particles']}")
    dpairs = [(a, b) for a, b in zip(runs["sphsolid_dfsph"], runs["splash_dfsph"])
              if "error" not in a and "error" not in b]
    if dpairs:
        per_frame = [(a["wall_s"] / max(len(a["frames"]), 1))
                     / (b["wall_s"] / max(len(b["frames"]), 1)) for a, b in dpairs]
        ratio = ratio or {}
        ratio["dfsph_s_per_frame_per_repeat"] = per_frame
        ratio["dfsph_s_per_frame_median"] = C.median(per_frame)
    res = {"study": "splishsplash_race", "quick": args.quick, "threads": args.threads,
           "repeats": args.repeats, "problem": problem, "peer": peer, "summary": summary,
           "ratio": ratio, "runs": runs, "machine": C.finish_machine(info)}
    md = render(res)
    if ratio and ratio.get("warning"):
        md += "\n\n**Warning:** " + ratio["warning"]
    out = C.write_results(args.name, res, md, args.out)
    print(md)
    print(f"\nwrote {out / args.name}.md and .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
