"""One speed setting on and off from the same restored state: CPU time per step, 1 thread.

    sphsolid run scenes/duck_sink.toml --out /tmp/ds --set simulation.end_time=0.3
    python benchmarks/restored_ab.py scenes/duck_sink.toml /tmp/ds neighbor_patch

Two simulations are restored from ``OUT/checkpoint.npz`` (the run's last frame). ``A`` runs
as shipped; ``B`` with the setting off: ``neighbor_patch`` (B searches the cells as soon as
one particle has moved half the skin) or ``cell_order`` (A renumbers its fluid particles
once, as a frame start does, B keeps the stored order; meaningful on a checkpoint written
without the renumbering, or after long stretches of flow). Each then takes a few steps,
and they alternate chunks of ``--steps`` steps, timed with ``time.process_time`` on one
Numba thread: CPU time is less disturbed than wall time by other use of a shared machine
(the hypervisor's steal time). Reports medians of ``--repeats`` chunks and their ratio;
prints only.
"""
from __future__ import annotations

import argparse
import statistics
import time


def restored(scene_path: str, out: str):
    from sphsolid import checkpoint
    from sphsolid.assemble import assemble
    from sphsolid.scene import load_scene
    from sphsolid.simulation import Simulation, frame_times

    scene = load_scene(scene_path)
    asm = assemble(scene, scene_path)
    sim = Simulation(scene, asm)
    ck = checkpoint.read(f"{out}/{checkpoint.NAME}")
    # the frame schedule through the checkpoint's frame (the run may have had a shorter
    # end_time: the fingerprint leaves it out)
    t = float.fromhex(ck["meta"]["t_hex"])
    times = frame_times(max(scene.simulation.end_time, t + 1.0), scene.simulation.fps)
    checkpoint.restore(sim, ck, checkpoint.fingerprint(scene, asm), times, out)
    sim.t_next_frame = sim.t + 1.0  # no frame start inside the timed steps
    return sim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("out", help="a run's output folder (its checkpoint.npz)")
    ap.add_argument("setting", choices=("neighbor_patch", "cell_order"))
    ap.add_argument("--steps", type=int, default=10, help="steps per timed chunk")
    ap.add_argument("--repeats", type=int, default=7, help="chunks per simulation")
    args = ap.parse_args(argv)
    import numba

    numba.set_num_threads(1)
    a, b = restored(args.scene, args.out), restored(args.scene, args.out)
    if args.setting == "neighbor_patch":
        b.cells.patch_fraction = 0.0
    else:
        a.cell_order()
    for sim in (a, b):
        sim.cells.invalidate()
        for _ in range(3):
            sim.step()
    times = {"A": [], "B": []}
    for _ in range(args.repeats):
        for key, sim in (("A", a), ("B", b)):
            t0 = time.process_time()
            for _ in range(args.steps):
                sim.step()
            times[key].append(1e3 * (time.process_time() - t0) / args.steps)
    ma, mb = statistics.median(times["A"]), statistics.median(times["B"])
    print(f"{args.scene} from t = {a.t:.4g} s, {args.setting}: on {ma:.2f} ms, off {mb:.2f} ms "
          f"CPU per step (1 thread, medians of {args.repeats} chunks of {args.steps}); "
          f"off / on = {mb / ma:.3f}")
    print("  chunks on:  " + ", ".join(f"{x:.2f}" for x in times["A"]))
    print("  chunks off: " + ", ".join(f"{x:.2f}" for x in times["B"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
