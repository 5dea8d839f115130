"""The effects a step can hold, one line each, in the order their passes run within a
stage (the stages themselves run in ``effect.STAGES`` order).

``step.build_passes`` builds the passes of the effects a scene calls for, and of the
effects those require, and nothing else. Adding an effect is one module that declares an
``EFFECT`` (``effect.Effect``) and one line here: ``docs/effects.md``. An effect whose
passes limit the time step comes before the integrator, whose time step takes its limits
from the passes built before it.
"""
from __future__ import annotations

from .. import emitter
from . import (artificial_viscosity_monaghan1992, body_force, density, elasticity_paper, hold,
               integrator, neighbor_search, particle_shifting_lind2012, pressure_av_fused,
               pressure_dfsph, pressure_wcsph, surface_tension_mueller2003,
               surface_tension_paper, transport_velocity_adami2013, viscosity_paper)

EFFECTS = (
    emitter.EFFECT,                      # emit: nozzles append their layers
    neighbor_search.EFFECT,              # neighbors: for the pair effects
    density.EFFECT,                      # density: for the pair effects
    body_force.EFFECT,                   # forces: the first; resets the accumulator
    pressure_wcsph.EFFECT,               # eos, forces
    pressure_dfsph.EFFECT,               # forces (divergence), integrate (density)
    viscosity_paper.EFFECT,              # forces
    artificial_viscosity_monaghan1992.EFFECT,  # forces
    surface_tension_paper.EFFECT,        # forces
    surface_tension_mueller2003.EFFECT,  # forces
    elasticity_paper.EFFECT,             # forces
    transport_velocity_adami2013.EFFECT,  # forces (its A term), after_integrate (the move)
    integrator.EFFECT,                   # time_step, integrate
    particle_shifting_lind2012.EFFECT,   # after_integrate
    hold.EFFECT,                         # after_integrate
)

#: Pairs of passes done in one traversal where a step holds both.
FUSIONS = (
    pressure_av_fused.FUSION,
)
