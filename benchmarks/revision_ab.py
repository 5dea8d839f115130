"""One code change measured side by side: steps of a restored state under two git revisions.

    sphsolid run scenes/duck_stream.toml --out /tmp/st --set simulation.end_time=2.5
    python benchmarks/revision_ab.py 8a1dee3 scenes/duck_stream.toml /tmp/st

``BASE`` is checked out (``git worktree``, detached) into a temporary folder; the working
tree is the other side. Each repeat runs one fresh process per side, alternating, and each
process restores ``OUT/checkpoint.npz`` (both revisions must read its format), takes
``--warm`` steps, then ``--chunks`` chunks of ``--steps`` steps, timed in CPU time
(``time.process_time``) on ``--threads`` Numba threads (default 1: CPU time on one thread
is the measure least disturbed by other use of a shared machine), and reports the median
chunk and the time per pass. Each side has its own Numba cache (one per source path), so
its first repeat may compile: ``--repeats`` are all reported and the medians use every
repeat after the first. Prints a table; ``--json PATH`` also writes every number.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

_CHILD = r"""
import json, statistics, sys, time
repo, here, scene_path, out, threads, warm, chunks, steps = sys.argv[1:9]
sys.path.insert(0, repo)  # the side's sphsolid, then this tree's benchmarks (its helper
sys.path.insert(1, here)  # imports sphsolid inside the function: the side's)
import numba
numba.set_num_threads(int(threads))
import sphsolid
from restored_ab import restored
sim = restored(scene_path, out)
for _ in range(int(warm)):
    sim.step()
for k in sim.timers:
    sim.timers[k] = 0.0
per = []
for _ in range(int(chunks)):
    t0 = time.process_time()
    for _ in range(int(steps)):
        sim.step()
    per.append(1e3 * (time.process_time() - t0) / int(steps))
n = int(chunks) * int(steps)
print(json.dumps({"package": sphsolid.__file__, "t": sim.t, "cpu_ms_per_step": statistics.median(per),
                  "chunks": per,
                  "wall_ms_per_pass": {k: 1e3 * v / n for k, v in sim.timers.items()}}))
"""


def run_side(repo: str, args) -> dict:
    here = os.path.dirname(os.path.abspath(__file__))
    cmd = [sys.executable, "-c", _CHILD, repo, here, os.path.abspath(args.scene),
           os.path.abspath(args.out), str(args.threads), str(args.warm), str(args.chunks),
           str(args.steps)]
    env = dict(os.environ, PYTHONPATH=repo)
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=repo)
    if res.returncode != 0:
        raise SystemExit(f"{repo}: the timed process failed:\n{res.stderr[-2000:]}")
    d = json.loads(res.stdout.strip().splitlines()[-1])
    if not d["package"].startswith(os.path.realpath(repo)):
        raise SystemExit(f"{repo}: imported sphsolid from {d['package']}, not this tree")
    return d


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("base", help="git revision to compare the working tree with")
    ap.add_argument("scene")
    ap.add_argument("out", help="a run's output folder (its checkpoint.npz)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=4, help="processes per side")
    ap.add_argument("--warm", type=int, default=5)
    ap.add_argument("--chunks", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    here = os.path.realpath(os.path.join(os.path.dirname(__file__), ".."))
    with tempfile.TemporaryDirectory(prefix="sphsolid_ab_") as tmp:
        base_dir = os.path.join(tmp, "base")
        subprocess.run(["git", "-C", here, "worktree", "add", "--detach", base_dir, args.base],
                       check=True, capture_output=True)
        try:
            runs = {"base": [], "work": []}
            for _ in range(args.repeats):
                runs["base"].append(run_side(base_dir, args))
                runs["work"].append(run_side(here, args))
        finally:
            subprocess.run(["git", "-C", here, "worktree", "remove", "--force", base_dir],
                           capture_output=True)
    use = slice(1, None) if args.repeats > 1 else slice(None)
    med = {k: statistics.median(r["cpu_ms_per_step"] for r in v[use]) for k, v in runs.items()}
    print(f"{args.scene} from t = {runs['work'][0]['t']:.4g} s, {args.threads} thread(s), "
          f"CPU ms per step (median chunk per process; first repeat left out of the medians)")
    for k in ("base", "work"):
        print(f"  {k:5s} {med[k]:8.3f}   repeats: "
              + ", ".join(f"{r['cpu_ms_per_step']:.3f}" for r in runs[k]))
    print(f"  base / work = {med['base'] / med['work']:.3f}")
    passes = list(runs["work"][0]["wall_ms_per_pass"])
    for p in dict.fromkeys(list(runs["base"][0]["wall_ms_per_pass"]) + passes):
        vals = {k: statistics.median(r["wall_ms_per_pass"].get(p, 0.0) for r in v[use])
                for k, v in runs.items()}
        print(f"  {p:36s} base {vals['base']:7.3f}  work {vals['work']:7.3f} ms (wall)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"base": args.base, "scene": args.scene, "threads": args.threads,
                       "median_cpu_ms": med, "runs": runs}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
