"""The registry of effects (``physics/registry.py``, ``physics/effect.py``, ``docs/effects.md``):
a step holds the passes of the effects its scene calls for and no others, in stage order;
every declaration names real fields; and one module plus one registry line add an effect
(``tests/_example_damping.py``) that then does what its physics says."""
from __future__ import annotations

import math
from pathlib import Path

import _example_damping
import numpy as np
import pytest
import tomli_w

from sphsolid import simulation
from sphsolid.assemble import assemble
from sphsolid.physics import registry
from sphsolid.physics.effect import (CLOCK_FIELDS, CONTEXT_FIELDS, SETUP_FIELDS, STAGES,
                                     Effect, Pass)
from sphsolid.physics.integrator import Integrate
from sphsolid.physics.neighbor_search import Neighbors
from sphsolid.physics.surface_tension_mueller2003 import SurfaceTensionMueller
from sphsolid.physics.surface_tension_paper import SurfaceCurvature, SurfaceTensionPaper
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation
from sphsolid.state import FIELDS
from sphsolid.step import build_passes, effects_on

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def shipped(name, overrides=()):
    """A shipped scene (``scenes/NAME.toml``) and its assembly."""
    path = SCENES / f"{name}.toml"
    scene = load_scene(path, list(overrides))
    return scene, assemble(scene, path)


def coasting(tmp_path):
    """One fluid particle, far from the walls and with no gravity: it has no neighbour but
    itself, so its pressure force is 0 and it coasts; the passes are the pressure's, the
    body force, the clock and what a test adds."""
    data = {"simulation": {"end_time": 0.3, "fps": 30, "particle_spacing": 0.02,
                           "gravity": [0.0, 0.0, 0.0]},
            "container": {"type": "box", "lower": [0.0] * 3, "upper": [0.4] * 3},
            "materials": [{"name": "water", "density": 1000.0}],
            "bodies": [{"name": "puck", "material": "water", "shape": "box",
                        "lower": [0.1, 0.2, 0.2], "upper": [0.12, 0.22, 0.22],
                        "velocity": [0.1, 0.05, -0.02]}],
            "physics": {"pressure": {}}}
    p = tmp_path / "coasting.toml"
    p.write_text(tomli_w.dumps(data), encoding="utf-8")
    scene = load_scene(p)
    return scene, assemble(scene, p)


# --------------------------------------------------------------------------- declarations
def test_every_declaration_names_a_real_field_stage_and_effect():
    names = [e.name for e in registry.EFFECTS]
    assert len(set(names)) == len(names)
    pass_names = [p for e in registry.EFFECTS for p in e.passes]
    assert len(set(pass_names)) == len(pass_names)
    for e in registry.EFFECTS:
        assert isinstance(e, Effect)
        assert set(e.reads) <= set(FIELDS), (e.name, set(e.reads) - set(FIELDS))
        assert set(e.writes) <= set(FIELDS), (e.name, set(e.writes) - set(FIELDS))
        for declared in (e.context_reads, e.context_writes):
            assert set(declared) <= set(CONTEXT_FIELDS), (e.name, declared)
            assert not set(declared) & set(SETUP_FIELDS), (e.name, declared)
        assert set(e.passes.values()) <= set(STAGES), (e.name, e.passes)
        assert set(e.requires) <= set(names), (e.name, e.requires)
        assert e.doc


def test_every_context_value_an_effect_reads_has_a_writer_that_is_on_with_it():
    """A read of a value that another pass hands on (the neighbour lists, dt) is met by an
    effect the reader requires, or by one that is always on; the clock is the
    simulation's."""
    by_name = {e.name: e for e in registry.EFFECTS}
    always = {e.name for e in registry.EFFECTS
              if e.table is None and e.when is None and not e.on_demand}
    assert {"body_force", "integrator"} <= always

    def required(name):
        out, todo = set(), list(by_name[name].requires)
        while todo:
            n = todo.pop()
            if n not in out:
                out.add(n)
                todo.extend(by_name[n].requires)
        return out

    for e in registry.EFFECTS:
        writers = {e.name} | required(e.name) | always
        supplied = set(CLOCK_FIELDS).union(*(by_name[w].context_writes for w in writers))
        assert set(e.context_reads) <= supplied, (e.name, set(e.context_reads) - supplied)


# --------------------------------------------------------------------------- what is built
def test_a_scene_without_surface_tension_builds_no_surface_tension_pass():
    scene, asm = shipped("dam_break")
    on = [e.name for e in effects_on(scene, asm)]
    assert not any(n.startswith("surface_tension") for n in on)
    kinds = (SurfaceTensionPaper, SurfaceCurvature, SurfaceTensionMueller)
    assert not any(isinstance(p, kinds) for p in build_passes(scene, asm))


@pytest.mark.parametrize("model, kinds", [
    ("paper_eq10", [SurfaceTensionPaper, SurfaceCurvature]),
    ("mueller2003", [SurfaceTensionMueller]),
])
def test_a_scene_with_surface_tension_builds_its_model_s_passes_only(model, kinds):
    scene, asm = shipped("droplet", [f"physics.surface_tension.model='{model}'"])
    built = [type(p) for p in build_passes(scene, asm)]
    st = [k for k in built if k in (SurfaceTensionPaper, SurfaceCurvature,
                                    SurfaceTensionMueller)]
    assert st == kinds


def test_elasticity_alone_builds_no_neighbour_search_and_a_hold_after_the_integration():
    scene, asm = shipped("elastic_plate")
    passes = build_passes(scene, asm)
    assert [p.name for p in passes] == ["body_force", "elastic_stress", "elastic_force",
                                        "time_step", "integrate", "hold"]
    assert not any(isinstance(p, Neighbors) for p in passes)


def test_the_passes_run_stage_by_stage_with_the_body_force_first_of_the_forces():
    scene, asm = shipped("droplet", ["physics.particle_shifting={}"])
    passes = build_passes(scene, asm)
    stages = [STAGES.index(p.stage) for p in passes]
    assert stages == sorted(stages)
    forces = [p.name for p in passes if p.stage == "forces"]
    assert forces[0] == "body_force"
    # the pressure and the artificial viscosity in one traversal, which the viscosity
    # follows
    assert forces[1:3] == ["pressure_and_artificial_viscosity", "viscosity"]
    assert [p.name for p in passes][:3] == ["neighbors", "density", "eos"]
    assert [p.name for p in passes][-3:] == ["time_step", "integrate", "particle_shifting"]


def test_a_pass_whose_name_its_effect_does_not_declare_is_refused(tmp_path):
    scene, asm = coasting(tmp_path)

    class Stray(Pass):
        name = "stray"

        def run(self, ctx):
            pass

    bad = Effect("bad", passes={"other": "forces"}, doc="declares another pass",
                 build=lambda scene, asm, earlier: [Stray()])
    with pytest.raises(ValueError, match="stray"):
        build_passes(scene, asm, effects=registry.EFFECTS + (bad,))


# --------------------------------------------------------------------------- adding one
def with_damping(monkeypatch):
    """The registry plus one line: the example module's effect."""
    effects = registry.EFFECTS + (_example_damping.EFFECT,)
    monkeypatch.setattr(simulation, "build_passes",
                        lambda scene, asm: build_passes(scene, asm, effects=effects))


def test_one_module_and_one_registry_line_add_an_effect_with_the_expected_physics(
        tmp_path, monkeypatch):
    """The example damping on a lone particle coasting without gravity: v(t) = v0
    exp(-t / tau), to 1e-12 relative (the factors exp(-dt / tau) of the steps multiply to
    exp(-t / tau) up to round-off); without the line, v stays v0 exactly."""
    scene, asm = coasting(tmp_path)
    nb = asm.state.n_boundary
    assert asm.state.n - nb == 1
    v0 = asm.state.v[nb].copy()
    with_damping(monkeypatch)
    sim = Simulation(scene, asm)
    assert sim.pass_names == ["neighbors", "density", "eos", "body_force", "pressure",
                              "time_step", "integrate", "damping"]
    sim.refresh_fields()
    tau = _example_damping.TAU
    for t in simulation.frame_times(0.3, 30)[1:]:
        sim.advance_to(t)
        assert sim.t == t
        np.testing.assert_allclose(asm.state.v[nb], v0 * math.exp(-t / tau), rtol=1e-12)
    assert sim.steps >= 60
    assert sim.timers["damping"] > 0.0

    scene, asm = coasting(tmp_path)
    monkeypatch.undo()
    sim = Simulation(scene, asm)
    assert "damping" not in sim.pass_names
    sim.advance_to(0.3)
    np.testing.assert_array_equal(asm.state.v[nb], v0)


def test_the_step_context_is_what_the_simulation_offers():
    """Passes read and write ``sim.ctx``; the simulation's attributes of the same names are
    the context's, so a pass run on the simulation itself sees the same values."""
    scene, asm = shipped("dam_break", ["simulation.particle_spacing=0.04"])
    sim = Simulation(scene, asm)
    sim.refresh_fields()
    assert sim.start is sim.ctx.start is not None
    sim.advance_to(1.0 / 30.0)
    assert (sim.t, sim.dt, sim.steps) == (sim.ctx.t, sim.ctx.dt, sim.ctx.steps)
    sim.dt = 1.5e-4
    assert sim.ctx.dt == 1.5e-4
    integrate = next(p for p in sim.passes if isinstance(p, Integrate))
    assert sim.clamped is integrate.clamped
