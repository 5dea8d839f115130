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
  ``none`` container: those faces are not walls, so the water leaves the domain there and
  is removed as outflow (before outflow was removed, the wall clamp held it there and it
  piled up against a face that is not drawn: a 1 m/s jet aimed up in a floor container
  made tens of thousands of clamp events per frame and 5.9 m/s).

At the end of a run, :func:`run_end_notes` says how many fluid particles left through
the open faces (a fact, not a warning) and, through :func:`clamp_note`, whether the wall
clamp held many solid particles against a face that is not a wall.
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
            f"leaves the domain there and is removed (run.json outflow); aim or slow the "
            f"jet to land inside, enlarge container.{face[0]}, or use "
            f"container.type = \"box\" to keep it")
    return notes


#: share of a frame's particle-steps the clamp at open faces may catch before a run's end
#: says so
CLAMP_SHARE = 1e-3


def outflow_line(frames: list, container: str) -> str | None:
    """How many fluid particles left a ``floor`` or ``none`` container through a face that
    is not a wall and were removed (``frames``: run.json's frame records), or None."""
    total = sum(rec.get("outflow", 0) for rec in frames)
    if container == "box" or total == 0:
        return None
    first = next(rec for rec in frames if rec.get("outflow", 0))
    faces = "its sides and top" if container == "floor" else "its faces"
    return (f"outflow: {total} fluid particle{'s' if total != 1 else ''} left the "
            f"{container!r} container through {faces}, which are not walls, and "
            f"{'were' if total != 1 else 'was'} removed (the first by t = "
            f"{first['time']:.4g} s; run.json outflow, frames[].outflow)")


def clamp_note(frames: list, n_moving: int, container: str) -> str | None:
    """A note for the end of a run in a ``floor`` or ``none`` container where, in some
    frame, the clamp at a face that is not a wall caught more than :data:`CLAMP_SHARE` of
    the particle-steps (run.json frames[].clamped_open). Fluid that crosses such a face
    leaves the run (outflow); a solid particle there is clamped instead, so that the solid
    stays whole, and a caught solid is held against a face that is not drawn. (The clamp
    at a wall, the floor included, is the safety net behind the wall particles, which
    catches a fast impact's first layer as a matter of course.)"""
    if container == "box":
        return None
    worst, at, total = 0.0, None, 0
    for prev, rec in zip(frames, frames[1:]):
        steps = rec["step"] - prev["step"]
        caught = rec.get("clamped_open", 0)
        total += caught
        if steps > 0 and n_moving > 0:
            share = caught / (steps * n_moving)
            if share > worst:
                worst, at = share, rec
    if at is None or worst <= CLAMP_SHARE:
        return None
    return (f"the wall clamp held solid particles at faces that are not walls for {total} "
            f"particle-steps, up to {100 * worst:.2g}% of the particle-steps of a frame "
            f"(frame at t = {at['time']:.4g} s; run.json frames[].clamped_open): in a "
            f"{container!r} container the sides and top are not walls, so a solid is held "
            f"against a face that is not drawn; enlarge container.lower/upper or use "
            f"container.type = \"box\"")


def run_end_notes(frames: list, n_moving: int, container: str) -> list[tuple[str, str]]:
    """What the end of a run says about its open faces, as (kind, text) pairs: kind
    ``"fact"`` for the outflow, ``"note"`` for the clamp."""
    out = []
    line = outflow_line(frames, container)
    if line:
        out.append(("fact", line))
    note = clamp_note(frames, n_moving, container)
    if note:
        out.append(("note", note))
    return out


def density_ratio_notes(scene) -> list[str]:
    pr = scene.physics.pressure
    if pr is None or pr.model != "wcsph":
        # the keys these notes name are WCSPH's (DFSPH refuses them)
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
