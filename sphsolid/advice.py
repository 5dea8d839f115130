"""Notes on scene settings that the hard-case suite found unstable (tests/physics/test_hard_cases.py).

``sphsolid validate`` and ``sphsolid run`` print them; they never stop a run. Each note
names the measured failure and the key that fixes it:

* two fluids more than 100 times apart in rest density under the paper's mean pair
  pressure (``physics.pressure.interface = "mean"``): at 1:1000 the light fluid at rest
  reached 11.5 m/s and 27% compression in 0.15 s; ``"density_weighted"`` keeps it under
  0.5 m/s and 2.3%;
* a solid more than 10 times lighter than a fluid under one speed of sound
  (``multiphase = "same_sound_speed"``): at 1:100 the solid's density read 18% over rest
  at 0.04 s; ``"same_stiffness"`` keeps it at 0.7%;
* a nozzle whose jet, thrown ballistically, reaches a side or the top of a ``floor`` or
  ``none`` container: those faces are not walls, so the wall clamp holds the water there
  and it piles up against a face that is not drawn (a 1 m/s jet aimed up in a floor
  container: tens of thousands of clamp events per frame, 5.9 m/s).
"""
from __future__ import annotations

import numpy as np

#: density ratios beyond which the suite's cases fail with the default keys
FLUID_RATIO = 100.0
LIGHT_SOLID_RATIO = 10.0


def scene_notes(scene) -> list[str]:
    """Every note on the scene, for ``validate`` and ``run``."""
    return density_ratio_notes(scene) + open_domain_notes(scene)


def open_domain_notes(scene, samples: int = 400) -> list[str]:
    """A note per nozzle whose jet leaves a ``floor`` or ``none`` container through a face
    that is not a wall, before it lands on the floor (``floor``) or the run ends: the jet's
    axis followed as a ballistic path, x = c + v t + g t^2 / 2."""
    con = scene.container
    if con.type == "box" or not scene.emitters:
        return []
    g = np.asarray(scene.simulation.gravity, dtype=float)
    lo, hi = np.asarray(con.lower, dtype=float), np.asarray(con.upper, dtype=float)
    notes = []
    for i, e in enumerate(scene.emitters):
        d = np.asarray(e.direction, dtype=float)
        d = d / np.abs(d).max()  # first, so that the norm of [1e200, 1e200, 0] is finite
        v = e.speed * d / np.linalg.norm(d)
        t = np.linspace(0.0, max(scene.simulation.end_time - e.start, 0.0), samples)
        x = np.asarray(e.center) + np.outer(t, v) + 0.5 * np.outer(t * t, g)
        if con.type == "floor":  # the path ends where it lands
            landed = np.nonzero(x[:, 2] < lo[2])[0]
            if len(landed):
                x = x[:landed[0]]
        out = np.nonzero(np.any((x < lo) | (x > hi), axis=1))[0]
        if not len(out):
            continue
        k = out[0]
        axis = int(np.argmax(np.maximum(lo - x[k], x[k] - hi)))
        face = ("lower" if x[k, axis] < lo[axis] else "upper", "xyz"[axis])
        bound = (lo if face[0] == "lower" else hi)[axis]
        notes.append(
            f"emitters[{i}] {e.name!r}: its jet reaches the container's {face[0]} "
            f"{face[1]} face ({face[1]} = {bound:g} m) {t[k]:.3g} s after leaving the "
            f"nozzle; in a {con.type!r} container that face is not a wall, so the water "
            f"piles up against it; aim or slow the jet to land inside, enlarge "
            f"container.{face[0]}, or use container.type = \"box\"")
    return notes


#: share of a frame's particle-steps the wall clamp may catch before a run's end says so
CLAMP_SHARE = 1e-3


def clamp_note(frames: list, n_moving: int, container: str) -> str | None:
    """A note for the end of a run in a ``floor`` or ``none`` container where, in some
    frame, the wall clamp caught more than :data:`CLAMP_SHARE` of the particle-steps
    (``frames``: run.json's frame records). The sides and top of such a container are no
    walls, so a caught particle is water held against a face that is not drawn: it piles
    up there instead of leaving. (In a closed box the clamp is the safety net behind the
    wall particles, which catches a fast impact's first layer as a matter of course.)"""
    if container == "box":
        return None
    worst, at, total = 0.0, None, 0
    for prev, rec in zip(frames, frames[1:]):
        steps = rec["step"] - prev["step"]
        total += rec["clamped"]
        if steps > 0 and n_moving > 0:
            share = rec["clamped"] / (steps * n_moving)
            if share > worst:
                worst, at = share, rec
    if at is None or worst <= CLAMP_SHARE:
        return None
    return (f"the wall clamp caught {total} particle-steps, up to {100 * worst:.2g}% of "
            f"the particle-steps of a frame (frame at t = {at['time']:.4g} s; run.json "
            f"frames[].clamped): in a {container!r} container the sides and top are not "
            f"walls, so the water piles up against them instead of leaving; enlarge "
            f"container.lower/upper or use container.type = \"box\"")


def density_ratio_notes(scene) -> list[str]:
    pr = scene.physics.pressure
    if pr is None:
        return []
    used = {b.material for b in scene.bodies} | {e.material for e in scene.emitters}
    mats = [m for m in scene.materials if m.name in used]
    fluids = [m for m in mats if m.kind == "fluid"]
    solids = [m for m in mats if m.kind == "solid"]
    notes = []
    if fluids and pr.interface == "mean":
        heavy = max(fluids, key=lambda m: m.density)
        light = min(fluids, key=lambda m: m.density)
        if heavy.density > FLUID_RATIO * light.density:
            notes.append(
                f"fluids {heavy.name!r} and {light.name!r} are 1:{heavy.density / light.density:.3g} "
                f"apart in density; with physics.pressure.interface = \"mean\" the light one is "
                f"kicked by the heavy one's pressure noise (1:1000 at rest: 11.5 m/s in 0.15 s); "
                f"set physics.pressure.interface = \"density_weighted\"")
    if fluids and solids and pr.multiphase == "same_sound_speed":
        heavy = max(fluids, key=lambda m: m.density)
        light = min(solids, key=lambda m: m.density)
        if heavy.density > LIGHT_SOLID_RATIO * light.density:
            notes.append(
                f"solid {light.name!r} is {heavy.density / light.density:.3g} times lighter than "
                f"fluid {heavy.name!r}; with one speed of sound its pressure stiffness is too "
                f"small and the fluid crowds into it (1:100: 18% over rest density); set "
                f"physics.pressure.multiphase = \"same_stiffness\"")
    return notes
