"""Time to first step, with a cold and with a warm Numba cache.

    python benchmarks/startup.py                  # dam_break and duck_stream, 3 repeats
    python benchmarks/startup.py --quick          # dam_break at d = 4 cm, 1 repeat

Each run is a fresh Python subprocess with ``NUMBA_CACHE_DIR`` pointing at a temporary
folder: empty for the cold run (every kernel compiled), then the same folder again for the
warm run (every kernel loaded from the cache). Numba's cache is keyed to the source
file's absolute path, so a fresh clone or a new install location starts cold. A run
reports its phases from its own clock (import sphsolid; ``api.load_scene``: read and check
the scene; ``api.simulation``: sample the bodies and walls, then neighbours, density and
pressure; the first full step) and the parent
times the whole subprocess, interpreter start-up included. Repeats: a new cold folder each
time; the median is reported, with the cache's file count and size after the cold run.

Writes ``benchmarks/results/startup.{md,json}``.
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

PHASES = ("import_s", "load_s", "build_s", "first_step_s", "to_first_step_s")


def worker(scene: str, overrides, threads: int) -> dict:
    t0 = time.perf_counter()
    import numba

    from sphsolid import api

    t1 = time.perf_counter()
    numba.set_num_threads(threads)
    sc = api.load_scene(C.SCENES / f"{scene}.toml", list(overrides))
    t2 = time.perf_counter()
    sim = api.simulation(sc)
    t3 = time.perf_counter()
    sim.t_next_frame = 1.0 / sc.simulation.fps
    sim.step()
    t4 = time.perf_counter()
    sim.step()
    t5 = time.perf_counter()
    return {"import_s": t1 - t0, "load_s": t2 - t1, "build_s": t3 - t2,
            "first_step_s": t4 - t3, "second_step_s": t5 - t4, "to_first_step_s": t4 - t0,
            "moving_particles": sim.state.n - sim.state.n_boundary,
            "wall_particles": sim.state.n_boundary, "passes": sim.pass_names,
            "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR")}


def cache_stats(folder: str) -> dict:
    files = [p for p in Path(folder).rglob("*") if p.is_file()]
    return {"files": len(files), "index_files": sum(p.suffix == ".nbi" for p in files),
            "bytes": sum(p.stat().st_size for p in files)}


def one(scene, overrides, threads, cache_dir, timeout) -> dict:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        rfile = f.name
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, NUMBA_NUM_THREADS=str(max(threads, 1)))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", scene, "--result", rfile,
           "--threads", str(threads)] + [a for o in overrides for a in ("--set", o)]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            return {"error": f"exit {p.returncode}: {(p.stderr or p.stdout)[-600:]}"}
        r = json.loads(Path(rfile).read_text())
        r["process_wall_s"] = wall
        return r
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout} s"}
    finally:
        os.unlink(rfile)


def render(res: dict) -> str:
    L = ["# Time to first step: cold and warm Numba cache", ""]
    L += C.machine_md(res["machine"]) + [""]
    L += [f"Fresh subprocess per run, {res['threads']} Numba threads; cold: empty "
          f"NUMBA_CACHE_DIR; warm: the same folder again. Median of {res['repeats']} "
          f"(a new cold folder each time). Seconds.", ""]
    rows = []
    for key, s in res["scenes"].items():
        for mode in ("cold", "warm"):
            m = s[mode]
            rows.append([key, mode, s.get("moving_particles"), m.get("import_s"),
                         m.get("load_s"), m.get("build_s"), m.get("first_step_s"),
                         m.get("to_first_step_s"), m.get("process_wall_s"),
                         m.get("second_step_s")])
        rows.append([key, "cold / warm", None, None, None, None, None,
                     s.get("ratio_to_first_step"), s.get("ratio_process"), None])
    L += C.md_table(["scene", "cache", "particles", "import", "load scene",
                     "build (sample, fields)", "first step", "to first step (in process)",
                     "whole process", "second step"], rows)
    for key, s in res["scenes"].items():
        cs = s.get("cache")
        if cs:
            L += ["", f"{key}: the cold run left {cs['files']} cache files "
                      f"({cs['index_files']} functions' indexes, {cs['bytes'] / 2 ** 20:.1f} MiB)."]
    return "\n".join(L)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="+", default=["dam_break", "duck_stream"])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--quick", action="store_true",
                    help="dam_break at d = 4 cm, 1 repeat (the cold compile still takes a while)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--name", default=None)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        r = worker(args.worker, args.set, args.threads)
        Path(args.result).write_text(json.dumps(r))
        return 0
    if args.quick:
        args.scenes, args.repeats = ["dam_break"], 1
        args.set = args.set + ["simulation.particle_spacing=0.04"]
    name = args.name or ("startup_quick" if args.quick else "startup")
    info = C.machine_info(args.threads)
    scenes = {}
    for scene in args.scenes:
        runs = {"cold": [], "warm": []}
        cache = None
        for rep in range(args.repeats):
            with tempfile.TemporaryDirectory(prefix="sphsolid_numba_cache_") as cdir:
                for mode in ("cold", "warm"):
                    print(f"[startup] {scene} repeat {rep + 1}/{args.repeats}: {mode}", flush=True)
                    r = one(scene, args.set, args.threads, cdir, args.timeout)
                    runs[mode].append(r)
                    print(f"[startup]   {r.get('to_first_step_s', r.get('error'))}", flush=True)
                    if mode == "cold" and cache is None:
                        cache = cache_stats(cdir)
        s = {"runs": runs, "cache": cache}
        for mode in ("cold", "warm"):
            ok = [r for r in runs[mode] if "error" not in r]
            s[mode] = {k: C.median([r[k] for r in ok]) for k in PHASES + ("process_wall_s",
                                                                         "second_step_s")} if ok else {}
            if ok:
                s["moving_particles"] = ok[0]["moving_particles"]
        if s["cold"] and s["warm"]:
            s["ratio_to_first_step"] = s["cold"]["to_first_step_s"] / s["warm"]["to_first_step_s"]
            s["ratio_process"] = s["cold"]["process_wall_s"] / s["warm"]["process_wall_s"]
        scenes[scene + (" (" + ", ".join(args.set) + ")" if args.set else "")] = s
    res = {"study": "startup", "quick": args.quick, "threads": args.threads,
           "repeats": args.repeats, "overrides": args.set, "scenes": scenes,
           "machine": C.finish_machine(info)}
    md = render(res)
    out = C.write_results(name, res, md, args.out)
    print(md)
    print(f"\nwrote {out / name}.md and .json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
