"""Fluid surfaces against splashsurf on the same frames: volume, flatness, pieces, time.

    pip install -e '.[bench]'          # pysplashsurf, for the comparison
    python benchmarks/surface_quality.py --threads 2 --repeats 3

Runs ``scenes/hydrostatic_tank.toml`` (3.5 s) and ``scenes/duck_stream.toml`` (3 s) into
``--runs`` (default ``out/surface_quality``; runs found there finished are reused), then
makes each water surface three ways on the same particles:

* **sphsolid**: what ``sphsolid mesh`` makes by default (colour field, iso 0.6, grid
  0.35 d, surfaces that meet the walls', 25 feature-weighted Laplacian steps with the
  volume restored, 10 normal-smoothing rounds);
* **sphsolid raw**: the same with ``--smoothing 0 --normal-smoothing 0``;
* **splashsurf**: ``pysplashsurf.reconstruction_pipeline`` with the settings its README
  recommends and the same kernel and grid: particle radius d/2, smoothing length 2 radii
  (support 2 d, as ours), cube size 0.7 radii (0.35 d), iso 0.6, smoothing weights on
  (normalisation 13), 25 mesh and 10 normal smoothing iterations, mesh clean-up on.

Measures, on each (tolerances of issue #27's "done when"):

* **volume** against ``N m / rho0`` of the water particles (within 3%);
* **flatness** of the tank's resting pool (its last frame): the area-weighted RMS angle
  between vertical and the normals of the top's faces, those within 2 d of the highest
  particle and at least 2 d from the side walls (at most 2 degrees);
* **flicker**: the largest change of the pool's volume between consecutive frames over
  the last six (at most 0.5%);
* **pieces** of duck_stream's water at t = 1, 2 and 3 s;
* **time** per frame of the water surface alone (median of ``--repeats``, the two tools
  alternating, after a warm-up; ``--threads`` Numba threads and ``RAYON_NUM_THREADS``).

Pictures: the pool and duck_stream at t = 2 s rendered with POV-Ray as ``sphsolid
render`` does, sphsolid's surface on the left and splashsurf's on the right (the duck is
its skinned mesh in both): ``benchmarks/results/surface_quality_{pool,stream}.png``.
Writes ``benchmarks/results/surface_quality.{md,json}``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = {"pool": ("hydrostatic_tank", None), "stream": ("duck_stream", (30, 60, 90))}


def ensure_run(scene: str, runs: Path) -> Path:
    out = runs / scene
    record = out / "run.json"
    if record.is_file() and json.loads(record.read_text()).get("status") == "completed":
        return out
    cmd = [sys.executable, "-m", "sphsolid", "run", str(ROOT / "scenes" / f"{scene}.toml"),
           "--out", str(out), "--quiet"]
    cmd += ["--resume"] if (out / "checkpoint.npz").is_file() else ["--overwrite"]
    subprocess.run(cmd, check=True)
    return out


def splashsurf_mesh(x, d: float, rho0: float):
    import numpy as np
    import pysplashsurf

    from sphsolid.surface.field import SurfaceMesh

    md, _ = pysplashsurf.reconstruction_pipeline(
        np.ascontiguousarray(x, dtype=np.float64), particle_radius=0.5 * d,
        rest_density=rho0, smoothing_length=2.0, cube_size=0.7, iso_surface_threshold=0.6,
        mesh_smoothing_weights=True, mesh_smoothing_weights_normalization=13.0,
        mesh_smoothing_iters=25, normals_smoothing_iters=10, mesh_cleanup=True,
        compute_normals=True, subdomain_grid=True)
    m = md.mesh
    v = np.asarray(m.vertices, dtype=np.float64)
    f = np.asarray(m.triangles, dtype=np.int64)
    n = np.asarray(md.point_attributes["normals"], dtype=np.float64)
    return SurfaceMesh(v, f, n)


def measures(mesh, nominal: float, top=None) -> dict:
    from sphsolid.surface.measure import components, normal_tilt, volume

    out = {"volume_ratio": volume(mesh.vertices, mesh.faces) / nominal,
           "pieces": components(mesh.faces, len(mesh.vertices)),
           "triangles": int(len(mesh.faces))}
    if top is not None:
        out["tilt_rms_deg"], out["tilt_max_deg"] = normal_tilt(mesh.vertices, mesh.faces,
                                                               select=top(mesh))
    return out


def pool_top(run, frame, rows):
    """The faces of the pool's top: within 2 d of the highest particle, at least 2 d from
    the side walls."""
    import numpy as np

    c = run.scene.container
    lo, hi = np.asarray(c.lower), np.asarray(c.upper)
    z_top = frame["x"][rows, 2].max()
    margin = 2.0 * run.d

    def select(mesh):
        v, f = mesh.vertices, mesh.faces
        cen = (v[f[:, 0]] + v[f[:, 1]] + v[f[:, 2]]) / 3.0
        inner = np.all((cen[:, :2] > lo[:2] + margin) & (cen[:, :2] < hi[:2] - margin), axis=1)
        return inner & (cen[:, 2] > z_top - margin)
    return select


def render_side_by_side(run, k: int, ours_dir: Path, theirs_mesh, dst: Path,
                        width: int, height: int, threads: int):
    """POV-Ray pictures of frame k: ours (the run's meshes) | splashsurf's water."""
    from PIL import Image, ImageDraw

    from sphsolid.io import layout
    from sphsolid.surface.meshing import Settings, frame_record, mesh_frame
    from sphsolid.surface.povray import render_frame
    from sphsolid.surface.writers import write_obj, write_ply, write_pov_inc

    mesh_frame(run.out, k, Settings(), force=True)
    twin = ours_dir.parent / (ours_dir.name + "_splashsurf")
    shutil.rmtree(twin, ignore_errors=True)
    twin.mkdir(parents=True)
    for name in (layout.SCENE, layout.PARTICLES, layout.WALLS, layout.RUN_RECORD):
        if (run.out / name).exists():
            (twin / name).symlink_to((run.out / name).resolve())
    (twin / layout.MESHES).mkdir()
    record = frame_record(run, k)
    for m in record["meshes"]:
        for ext in layout.MESH_EXTS:
            src = run.mesh_path(m["name"], k, ext)
            dst_mesh = layout.mesh_path(twin, m["name"], k, ext)
            if m["kind"] == "fluid":
                note = f"frame {k}, fluid {m['name']!r}, splashsurf"
                {"ply": write_ply, "obj": write_obj}.get(ext, lambda p, mm, c: None)(
                    dst_mesh, theirs_mesh, note)
                if ext == "inc":
                    write_pov_inc(dst_mesh, theirs_mesh, m["pov"], note)
            else:
                shutil.copyfile(src, dst_mesh)
        if m["kind"] == "fluid":
            m.update(method="splashsurf", vertices=len(theirs_mesh.vertices),
                     faces=len(theirs_mesh.faces))
    layout.mesh_record_path(twin, k).write_text(json.dumps(record), encoding="utf-8")
    pictures = []
    for out in (run.out, twin):
        render_frame(out, k, width, height, 0.3, threads=threads, force=True)
        pictures.append(Image.open(layout.render_path(out, k)).convert("RGB"))
    both = Image.new("RGB", (2 * width, height), "white")
    for i, (pic, label) in enumerate(zip(pictures, ("sphsolid", "splashsurf"))):
        both.paste(pic, (i * width, 0))
        ImageDraw.Draw(both).text((i * width + 8, 6), label, fill=(0, 0, 0))
    both.save(dst)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default="out/surface_quality")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--width", type=int, default=480)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--no-pictures", action="store_true")
    ap.add_argument("--results", default=str(ROOT / "benchmarks" / "results"))
    args = ap.parse_args(argv)
    os.environ["RAYON_NUM_THREADS"] = str(args.threads)  # splashsurf's pool, before import

    import numba
    import numpy as np

    from sphsolid.simulation import versions
    from sphsolid.surface.meshing import Settings, field_surface, open_run

    numba.set_num_threads(args.threads)
    runs = Path(args.runs)
    results = Path(args.results)
    table = {}
    timing = {"sphsolid": [], "splashsurf": []}
    pictures = {}
    for case, (scene, frames) in CASES.items():
        run = open_run(ensure_run(scene, runs))
        ks = sorted(run.frames)
        chosen = ks[-6:] if frames is None else [k for k in frames if k in run.frames]
        for k in chosen:
            frame = run.read_frame(k)
            rows = np.nonzero(frame["kind"] == 0)[0]
            x = frame["x"][rows]
            rho0 = float(run.rest_density[frame["body"][rows[0]]])
            nominal = float(np.sum(run.mass[frame["body"][rows]])) / rho0
            top = pool_top(run, frame, rows) if case == "pool" else None
            made = {}
            for name, fn in (("sphsolid", lambda: field_surface(run, frame, rows, Settings())),
                             ("sphsolid raw", lambda: field_surface(
                                 run, frame, rows, Settings(smoothing=0, normal_smoothing=0))),
                             ("splashsurf", lambda: splashsurf_mesh(x, run.d, rho0))):
                made[name] = fn()  # also the warm-up of the timed ones
            if case == "stream" or k == chosen[-1]:
                for _ in range(args.repeats):
                    for name, fn in (("sphsolid", lambda: field_surface(run, frame, rows,
                                                                       Settings())),
                                     ("splashsurf", lambda: splashsurf_mesh(x, run.d, rho0))):
                        t0 = time.perf_counter()
                        fn()
                        timing[name].append((case, k, time.perf_counter() - t0))
            table[(case, k)] = {name: measures(m, nominal, top) for name, m in made.items()}
            table[(case, k)]["particles"] = int(len(rows))
            if not args.no_pictures and ((case == "pool" and k == chosen[-1]) or
                                         (case == "stream" and k == 60)):
                dst = results / f"surface_quality_{case}.png"
                render_side_by_side(run, k, run.out, made["splashsurf"], dst, args.width,
                                    args.height, args.threads)
                pictures[case] = dst.name

    tools = ("sphsolid", "sphsolid raw", "splashsurf")
    lines = ["# Fluid surfaces against splashsurf", "",
             f"`python benchmarks/surface_quality.py --threads {args.threads} --repeats "
             f"{args.repeats}`; runs in `{args.runs}`. The settings of each tool, the measures "
             f"and their tolerances are in the script's docstring.", ""]
    pool = [k for (c, k) in table if c == "pool"]
    last = table[("pool", pool[-1])]
    lines += [f"## Resting pool (hydrostatic_tank, frame {pool[-1]})", "",
              "| surface | volume / N m/ρ0 | top tilt RMS [°] | top tilt max [°] | flicker [%] |",
              "|---|---|---|---|---|"]
    flicker = {}
    for t in tools:
        vols = [table[("pool", k)][t]["volume_ratio"] for k in pool]
        flicker[t] = 100 * max(abs(b / a - 1) for a, b in zip(vols, vols[1:]))
        m = last[t]
        lines.append(f"| {t} | {m['volume_ratio']:.4f} | {m['tilt_rms_deg']:.2f} | "
                     f"{m['tilt_max_deg']:.1f} | {flicker[t]:.3f} |")
    lines += ["", "flicker: the largest volume change between consecutive frames of "
                  f"{pool[0]}..{pool[-1]}.", "", "## duck_stream's water", "",
              "| frame | particles | " + " | ".join(f"{t} pieces | {t} volume" for t in tools)
              + " |", "|---|---|" + "---|---|" * len(tools)]
    for (c, k), row in table.items():
        if c != "stream":
            continue
        lines.append(f"| {k} | {row['particles']:,} | " + " | ".join(
            f"{row[t]['pieces']} | {row[t]['volume_ratio']:.4f}" for t in tools) + " |")
    lines += ["", "## Time per frame (water surface alone)", "",
              "| case | sphsolid [s] | splashsurf [s] | ratio |", "|---|---|---|---|"]
    ratios = {}
    for case in CASES:
        ours = statistics.median(t for c, _, t in timing["sphsolid"] if c == case)
        theirs = statistics.median(t for c, _, t in timing["splashsurf"] if c == case)
        ratios[case] = ours / theirs
        lines.append(f"| {case} | {ours:.3f} | {theirs:.3f} | {ours / theirs:.2f} |")
    ver = versions()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines += ["", f"Medians of {args.repeats} per frame (duck_stream's three frames, the "
                  f"pool's last), the tools alternating, after a "
                  f"warm-up; sphsolid's time includes the surfaces meeting the walls' and the "
                  f"other phases' and its smoothing.", ""]
    for case, name in pictures.items():
        lines += [f"![{case}: sphsolid left, splashsurf right]({name})", ""]
    lines += [f"sphsolid {ver['sphsolid']}, numpy {ver['numpy']}, numba {ver['numba']}, "
              f"{ver['platform']}, {os.cpu_count()} CPUs; load average {load:.1f} at the end "
              f"(a shared machine: compare rows of one run, not runs)."]
    results.mkdir(parents=True, exist_ok=True)
    (results / "surface_quality.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    data = {"cases": {f"{c}:{k}": v for (c, k), v in table.items()}, "flicker_pct": flicker,
            "time_ratio": ratios, "timing": timing, "versions": ver,
            "command": " ".join(["python", "benchmarks/surface_quality.py"] + (argv or sys.argv[1:]))}
    (results / "surface_quality.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
