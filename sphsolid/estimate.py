"""A run's wall time, estimated before it runs (``sphsolid validate --estimate``).

The estimate is the run's moving particle-steps times a cost per particle-step timed now,
on this machine and at the run's thread count, on a calibration block: a cube of
:data:`CALIBRATION_SIDE`³ particles of the scene's first fluid (or, in a scene of solids,
its first solid) at the scene's spacing, at rest on the floor of a closed box, with the
scene's physics tables. The particle-steps are the steps at the first time step
(``validate``'s) times the moving particles averaged over the run, each emitter's layers
added as they fall due.

It is an estimate, and says so: the time step shrinks where the flow is faster than the
start suggests, a splash's pair counts differ from a block's, and a machine shared with
other work runs slower. ``benchmarks/estimate.py`` compares it with real runs.
"""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: particles along each edge of the calibration cube
CALIBRATION_SIDE = 20
#: steps timed on the calibration block, after the first calls (compiling or loading
#: Numba's cache) and a few steps of warm-up
CALIBRATION_STEPS = 20
WARM_UP_STEPS = 3


@dataclass
class Estimate:
    seconds: float          # estimated wall time of the run [s]
    steps: int              # steps at the first time step
    particle_steps: float   # moving particle-steps of the run
    cost: float             # measured seconds per moving particle-step
    threads: int            # Numba threads it was measured at
    calibration_particles: int


def first_time_step(scene, asm, passes):
    """The first time step as the passes' own limits give it, with the expected speed and
    |g| standing in for the flow's: (dt, binding limit, every limit). ``validate`` prints
    it, and :func:`particle_steps` counts the run's steps at it."""
    from types import SimpleNamespace

    rule = scene.simulation.time_step
    probe = SimpleNamespace(rule=rule, h=asm.h)
    v = asm.expected_max_speed or 0.0
    g = math.sqrt(sum(x * x for x in scene.simulation.gravity))
    limits = {"max": rule.max}
    for p in passes:
        for name, value in p.dt_limits(probe, v, g):
            limits[name] = min(value, limits.get(name, math.inf))
    which = min(limits, key=limits.get)
    return limits[which], which, limits


def particle_steps(scene, asm, dt: float) -> tuple[float, int]:
    """(moving particle-steps, steps) of the run at the time step ``dt``: its moving
    particles averaged over the run, with each emitter's particles added when they are due
    and its budget as the cap."""
    end = scene.simulation.end_time
    steps = max(1, math.ceil(end / dt))
    t = (np.arange(400) + 0.5) * end / 400
    n = np.full(t.shape, float(asm.state.n - asm.state.n_boundary))
    for e in asm.emitters:
        n += e.expected(t)
    return float(n.mean()) * steps, steps


def calibration_scene(scene) -> dict:
    """The calibration block's scene as data: the scene's simulation settings and physics
    tables, one cube body, a closed box, no emitters."""
    from .scene import scene_to_dict

    data = scene_to_dict(scene)
    used = {b.material for b in scene.bodies} | {e.material for e in scene.emitters}
    mats = [m for m in scene.materials if m.name in used]
    fluid = [m for m in mats if m.kind == "fluid"]
    material = (fluid or mats)[0]
    d = scene.simulation.particle_spacing
    side = CALIBRATION_SIDE * d
    data["bodies"] = [{"name": "calibration", "material": material.name, "shape": "box",
                       "lower": [0.0, 0.0, 0.0], "upper": [side, side, side]}]
    data.pop("emitters", None)
    data["container"] = {"type": "box", "lower": [0.0, 0.0, 0.0],
                         "upper": [side, side, 1.5 * side],
                         "layers": scene.container.layers}
    data["simulation"]["end_time"] = 1.0
    data["simulation"]["gravity_ramp"] = 0.0
    data["output"] = {"dir": "calibration", "particles": False}
    return data


def seconds_per_particle_step(scene, threads: int) -> tuple[float, int]:
    """(seconds per moving particle-step, moving particles) of the calibration block at
    ``threads`` Numba threads."""
    import tomli_w

    from .assemble import assemble
    from .scene import load_scene
    from .simulation import Simulation
    from .surface.jobs import set_threads

    set_threads(threads)
    with tempfile.TemporaryDirectory(prefix="sphsolid_estimate_") as tmp:
        path = Path(tmp) / "calibration.toml"
        path.write_text(tomli_w.dumps(calibration_scene(scene)), encoding="utf-8")
        block = load_scene(path)
        asm = assemble(block, path)
    sim = Simulation(block, asm)
    sim.refresh_fields()
    sim.t_next_frame = block.simulation.end_time
    for _ in range(WARM_UP_STEPS):
        sim.step()
    t0 = time.perf_counter()
    for _ in range(CALIBRATION_STEPS):
        sim.step()
    wall = time.perf_counter() - t0
    moving = asm.state.n - asm.state.n_boundary
    return wall / (CALIBRATION_STEPS * moving), moving


def estimate(scene, asm, dt: float, threads: int) -> Estimate:
    """The run's wall time: :func:`particle_steps` at ``dt`` times the calibration's cost."""
    import numba

    work, steps = particle_steps(scene, asm, dt)
    cost, moving = seconds_per_particle_step(scene, threads)
    return Estimate(seconds=work * cost, steps=steps, particle_steps=work, cost=cost,
                    threads=numba.get_num_threads(), calibration_particles=moving)


def describe(est: Estimate) -> str:
    """One line for ``validate``: the figure first, then how it was made."""
    s = est.seconds
    when = (f"{s:.2g} s" if s < 10 else f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min" if s < 7200
            else f"{s / 3600:.1f} h")
    return (f"~{when} wall at {est.threads} thread{'s' * (est.threads != 1)} (an "
            f"estimate: {est.steps} steps, {est.particle_steps:.3g} particle-steps x "
            f"{est.cost * 1e6:.3g} us each, timed now on a block of "
            f"{est.calibration_particles} particles)")
