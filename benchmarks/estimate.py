"""How close ``sphsolid validate --estimate`` comes to the real wall time of a run.

    python benchmarks/estimate.py                  # dam_break 0.3 s, duck_stream, duck_sink 1 s
    python benchmarks/estimate.py --threads 1 --repeats 3

For each scene: the estimate (``sphsolid.estimate.estimate``, the same as ``validate
--estimate``), then the run itself, in this process with every kernel already loaded, its
frames not written (``output.particles = false``), timed from its first step to its last;
the ratio estimate / real, median over the repeats. The estimate is meant to be within 2x
of the real time on a shipped scene. A busy machine moves both figures: the report says
how busy it was.

Writes ``benchmarks/results/estimate.{md,json}``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CASES = {"dam_break": ["simulation.end_time=0.3"], "duck_stream": ["simulation.end_time=1.0"],
         "duck_sink": ["simulation.end_time=1.0"]}


def one(scene_name: str, overrides: list[str], threads: int) -> dict:
    from sphsolid import api

    path = ROOT / "scenes" / f"{scene_name}.toml"
    scene = api.load_scene(path, overrides + ["output.particles=false"])
    t0 = time.perf_counter()
    est = api.estimate(scene, threads=threads)
    est_wall = time.perf_counter() - t0
    sim = api.simulation(scene)
    sim.step()  # the first calls: not part of what the estimate estimates
    t0 = time.perf_counter()
    for t in api.frame_times(scene)[1:]:
        sim.advance_to(t)
    real = time.perf_counter() - t0
    return {"scene": scene_name, "overrides": overrides, "estimate_s": est.seconds,
            "real_s": real, "ratio": est.seconds / real, "steps_estimated": est.steps,
            "steps_real": sim.steps, "particle_steps_estimated": est.particle_steps,
            "cost_us": est.cost * 1e6, "estimate_took_s": est_wall}


def render(res: dict) -> str:
    lines = ["# validate --estimate against real runs", "",
             f"`python benchmarks/estimate.py --threads {res['threads']} --repeats "
             f"{res['repeats']}`: the estimate and the run, {res['threads']} threads, "
             f"median over {res['repeats']} repeats (each repeat: estimate, then run).", ""]
    rows = []
    for name, runs in res["cases"].items():
        rows.append([name, " ".join(runs[0]["overrides"]),
                     C.median([r["estimate_s"] for r in runs]),
                     C.median([r["real_s"] for r in runs]),
                     C.median([r["ratio"] for r in runs]),
                     runs[0]["steps_estimated"], runs[0]["steps_real"],
                     C.median([r["cost_us"] for r in runs])])
    lines += C.md_table(["scene", "--set", "estimate [s]", "real [s]", "estimate / real",
                         "steps estimated", "steps run", "us per particle-step (calibration)"],
                        rows)
    lines += [""] + C.machine_md(res["machine"])
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*", choices=sorted(CASES), help="these scenes only")
    args = ap.parse_args(argv)
    info = C.machine_info(args.threads)
    res = {"threads": args.threads, "repeats": args.repeats, "cases": {}}
    for name in args.only or CASES:
        res["cases"][name] = [one(name, CASES[name], args.threads)
                              for _ in range(args.repeats)]
        print(name, [round(r["ratio"], 3) for r in res["cases"][name]], flush=True)
    return C.publish(res, info, render, "estimate", False, None, None)


if __name__ == "__main__":
    raise SystemExit(main())
