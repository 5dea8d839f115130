"""A step is a tuple of small named passes, built once from the scene by :func:`build_passes`.

The passes come from the effects of ``physics/registry.py``: each effect declares the
scene table that turns it on, its passes and the stage each runs in
(``physics/effect.py``). An effect the scene does not call for produces no pass: the
stepper never looks at the scene again and never branches on what is enabled. The stages
run in the order of ``effect.STAGES`` (docs/effects.md (What an effect declares)): emit,
neighbours, density, EOS, forces (body force first, it resets the accumulator), time
step, integrate, and what follows the integration. Passes read and write a
:class:`StepContext`; each is timed under its name by the simulation.
"""
from __future__ import annotations

from .physics.effect import STAGES, Pass, StepContext, Unstable
from .physics.registry import EFFECTS, FUSIONS

__all__ = ["Pass", "StepContext", "Unstable", "build_passes", "effects_on"]


def effects_on(scene, asm, effects=EFFECTS):
    """The effects the scene calls for and those they require, in registry order."""
    by_name = {e.name: e for e in effects}
    on: set[str] = set()
    todo = [e.name for e in effects if e.called_for(scene, asm)]
    while todo:
        name = todo.pop()
        if name in on:
            continue
        if name not in by_name:
            raise KeyError(f"an effect requires {name!r}, which the registry does not list")
        on.add(name)
        todo.extend(by_name[name].requires)
    return [e for e in effects if e.name in on]


def _in_step_order(passes):
    """Stage by stage; within a stage, in the order the passes were built (stable)."""
    return sorted(passes, key=lambda p: STAGES.index(p.stage))


def _fuse(passes, fusions):
    """Each fusion whose two passes are both in one stage: the fused pass takes the first
    one's place and the second is dropped."""
    for f in fusions:
        first = [p for p in passes if type(p) is f.first]
        second = [p for p in passes if type(p) is f.second]
        if len(first) != 1 or len(second) != 1 or first[0].stage != second[0].stage:
            continue
        fused = f.build(first[0], second[0])
        fused.stage = first[0].stage
        passes = [fused if p is first[0] else p for p in passes if p is not second[0]]
    return passes


def build_passes(scene, asm, effects=EFFECTS, fusions=FUSIONS):
    """The step for this scene: only the passes of the effects it calls for.

    ``effects`` and ``fusions`` default to the registry's; each effect's ``build`` sees the
    passes of the effects before it, in step order (the time step takes its limits from
    them)."""
    passes: list[Pass] = []
    for effect in effects_on(scene, asm, effects):
        for p in effect.build(scene, asm, tuple(passes)):
            stage = effect.passes.get(p.name)
            if stage not in STAGES:
                raise ValueError(f"effect {effect.name!r} built a pass {p.name!r} with no "
                                 f"stage of {STAGES} in its declared passes {effect.passes}")
            p.stage = stage
            passes.append(p)
        passes = _in_step_order(_fuse(passes, fusions))
    return tuple(passes)
