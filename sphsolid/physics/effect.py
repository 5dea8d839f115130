"""What an effect declares, and the step context its passes read and write.

An *effect* is one physics model (or one piece of the clock) as the step sees it: the
scene table that turns it on, the passes it builds and the stage each runs in, the
particle fields (``state.FIELDS``) its passes read and write, and the fields of the
:class:`StepContext` they read and write. ``physics/registry.py`` lists the effects, one
line each, in the order their passes run within a stage; ``step.build_passes`` builds the
passes of the effects a scene calls for and nothing else. The design follows
SPlisHSPlasH's one-line registrations (``NonPressureForceRegistration.cpp``) and PySPH's
``Equation``, which declares the arrays it uses; ``docs/effects.md`` shows how to add one.

Passes talk to each other only through the state and the context: the neighbour pass
sets ``start``/``index``/``blocks``, the time-step pass sets ``dt``, the simulation keeps
the clock (``t``, ``t_next_frame``, ``steps``). Work arrays of one pass stay on the pass.
The set-up fields (:data:`SETUP_FIELDS`: the state, kernels, H, h, the time-step rule, the
cell list and the domain's periods) are there for every pass; an effect declares the other context fields it
reads and those it writes.
"""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field, fields
from typing import Callable, Mapping, Optional

import numpy as np

#: The stages of a step, in the order they run (docs/physics.md (Time step)). Within a
#: stage, passes run in the registry's order; the body force is the first force (it
#: resets the accumulator). ``refresh_fields`` runs the stages in :data:`FIELD_STAGES`.
STAGES = ("emit", "neighbors", "density", "eos", "forces", "time_step", "integrate",
          "after_integrate")

#: The stages that compute the fields of the current positions (frame 0's output).
FIELD_STAGES = ("neighbors", "density", "eos")


@dataclass(eq=False)
class StepContext:
    """Everything a pass reads besides its own parameters, and every value a pass hands
    to a later one. One per simulation; ``Simulation`` offers the same names."""

    state: object                # state.ParticleState
    kernels: object              # kernels.KernelSet
    H: float                     # support radius [m]
    h: float                     # smoothing length H / 2 [m]
    rule: object                 # scene.simulation.time_step (limits, CFL factors)
    cells: object = None         # neighbors.CellList the neighbour pass builds from
    # the domain's periods: [Lx, Ly, Lz, 1/Lx, 1/Ly, 1/Lz] [m, 1/m], 0 where an axis does
    # not wrap, None where none wraps (kernels.period_box); the pair loops take the
    # nearest image with it
    box: Optional[np.ndarray] = None
    # the clock, kept by the simulation
    t: float = 0.0               # time at the start of the step [s]
    t_next_frame: float = 0.0    # the next frame's time: the step lands on it [s]
    steps: int = 0               # steps taken before this one
    # set by the neighbour pass
    start: Optional[np.ndarray] = None   # CSR row starts of the neighbour lists
    index: Optional[np.ndarray] = None   # CSR neighbour indices
    blocks: Optional[np.ndarray] = None  # rows per thread for the pair loops
    # set by the time-step pass
    dt: float = 0.0              # this step's time step [s]
    dt_limit: str = ""           # the limit that set it (run.json's limited_by)
    v_max: float = 0.0           # the largest speed it saw [m/s]
    # set by the integrator
    clamp_count: int = 0         # wall clamps since the last frame
    open_clamp_count: int = 0    # of those, at a face that is not a wall (solid particles)
    leaving: Optional[np.ndarray] = None  # slots of the fluid that left this step (open face)
    # kept by the simulation, which removes the particles that left
    outflow_count: int = 0       # particles removed as outflow since the last frame


#: The names of the context's fields (what an effect may declare it reads or writes).
CONTEXT_FIELDS = tuple(f.name for f in fields(StepContext))

#: The context's fields that are set once, at set-up: every pass may read them.
SETUP_FIELDS = ("state", "kernels", "H", "h", "rule", "cells", "box")

#: The context's fields the simulation keeps (the clock).
CLOCK_FIELDS = ("t", "t_next_frame", "steps")


class Unstable(Exception):
    """The run cannot go on; ``quantity`` and ``ids`` (moving-particle ids) say why."""

    def __init__(self, message: str, quantity: str, ids=()):
        super().__init__(message)
        self.quantity = quantity
        self.ids = np.asarray(ids, dtype=np.int64)


class Pass:
    """One named step of the time step. ``build_passes`` sets ``stage``."""

    name = "pass"
    stage = None

    def run(self, ctx: StepContext) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def dt_limits(self, ctx, v_max: float, a_max: float):
        """(limit name, seconds) pairs this pass imposes on the next step; ``ctx`` needs
        ``rule`` and ``h`` only."""
        return ()

    def frame_record(self) -> dict:
        """Figures this pass adds to each frame's record in run.json, for the steps since
        the last frame (an implicit solve's iterations); it starts counting afresh."""
        return {}

    def frame_fields(self, ctx) -> dict:
        """Extra per-particle fields (moving particles) this pass adds to each frame."""
        return {}


class Buffers:
    """Per-particle work arrays sized to the state's capacity (emitters append particles).

    ``views(state)`` gives the arrays of the current particles as a named tuple, in the
    order the fields are given: ``b.normal`` or ``b[2]``."""

    def __init__(self, **fields):
        self.fields = fields  # name -> trailing shape
        self.cap = -1
        self.Views = namedtuple("Views", tuple(fields))

    def views(self, state):
        if self.cap < state.capacity:
            self.cap = state.capacity
            for k, shape in self.fields.items():
                dt = np.int8 if k == "reliable" else np.float64
                setattr(self, "_" + k, np.zeros((self.cap,) + shape, dtype=dt))
        return self.Views(*(getattr(self, "_" + k)[:state.n] for k in self.fields))


def table_of(scene, path: str):
    """The scene's value at a dotted path (``"physics.pressure"``, ``"emitters"``)."""
    value = scene
    for part in path.split("."):
        value = getattr(value, part)
    return value


@dataclass(frozen=True)
class Effect:
    """One registration: what turns an effect on, what it builds and what it touches.

    ``build(scene, asm, earlier)`` returns the effect's passes (``earlier``: the passes of
    the effects before it, in step order); each pass's ``name`` must be a key of
    ``passes``, whose value is the stage it runs in. The effect is on when its ``table``
    is set in the scene (not None, not empty) and ``when(scene, asm)`` holds, if given; an
    ``on_demand`` effect is on only when an effect that is on ``requires`` it. ``reads``
    and ``writes`` name particle fields (``state.FIELDS``); ``context_reads`` and
    ``context_writes`` name :class:`StepContext` fields besides :data:`SETUP_FIELDS`."""

    name: str
    passes: Mapping[str, str]
    build: Callable
    table: Optional[str] = None
    when: Optional[Callable] = None
    on_demand: bool = False
    requires: tuple = ()
    reads: tuple = ()
    writes: tuple = ()
    context_reads: tuple = ()
    context_writes: tuple = ()
    doc: str = field(default="", compare=False)

    def called_for(self, scene, asm) -> bool:
        """Whether the scene turns this effect on by itself (requirements aside)."""
        if self.on_demand:
            return False
        if self.table is not None:
            value = table_of(scene, self.table)
            if value is None or (isinstance(value, (tuple, list)) and not value):
                return False
        return self.when is None or bool(self.when(scene, asm))


@dataclass(frozen=True)
class Fusion:
    """Two passes of one stage done in a single traversal of the neighbour lists: where a
    step holds a pass of exactly type ``first`` and one of exactly type ``second`` in the
    same stage, ``build(first_pass, second_pass)`` replaces the first and the second is
    dropped. The fused pass is named ``name``."""

    name: str
    first: type
    second: type
    build: Callable
