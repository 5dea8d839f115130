"""A solid placed inside a fluid body carves the fluid's particles out
(``geometry/sampling.py``, ``sample_bodies``).

* The fluid loses exactly the lattice sites the solid claims: fluid + solid fill the
  fluid body's lattice, with no fluid particle closer than one spacing d to a solid one.
* The result does not depend on the order of the bodies.
* Two solids, or two fluids, sharing a site are still refused, also where a solid of the
  other kind claims the same site; a fluid carved away wholly is refused.
* Right after assembly the number density (Eq. (5)) next to the carved interface is the
  rest density, as in fluid that touches no solid: the two share one lattice, so the
  cavity has no gap and no overlap (tolerance 1e-9 relative; measured 3e-15).
"""
from __future__ import annotations

import textwrap

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sphsolid.assemble import assemble
from sphsolid.scene import SceneError, load_scene
from sphsolid.simulation import Simulation
from sphsolid.state import Kind

HEAD = """
[simulation]
end_time = 0.01
fps = 100
particle_spacing = 0.01

[container]
type = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.1, 0.1, 0.12]

[[materials]]
name = "water"
density = 1000.0

[[materials]]
name = "jelly"
kind = "solid"
density = 1200.0
youngs_modulus = 1.0e5

[physics.pressure]

[physics.elasticity]
"""

WATER = """
[[bodies]]
name = "water"
material = "water"
shape = "box"
lower = [0.0, 0.0, 0.0]
upper = [0.1, 0.1, 0.1]
"""

SPHERE = """
[[bodies]]
name = "sphere"
material = "jelly"
shape = "sphere"
center = [0.05, 0.05, 0.05]
radius = 0.03
"""

# a solid box that sticks out of the water's surface (z = 0.1) into the air above it
POST = """
[[bodies]]
name = "post"
material = "jelly"
shape = "box"
lower = [0.0, 0.0, 0.06]
upper = [0.02, 0.02, 0.12]
"""


def scene_of(tmp_path, *bodies, name="scene.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(HEAD) + "".join(textwrap.dedent(b) for b in bodies),
                 encoding="utf-8")
    return p


def assembled(path):
    scene = load_scene(path)
    return scene, assemble(scene, path)


def body_positions(asm):
    """{body name: its particles' positions as a set of lattice indices}."""
    s = asm.state
    out = {}
    for b, info in enumerate(asm.bodies):
        x = s.x[s.n_boundary:s.n][s.body[s.n_boundary:s.n] == b]
        k = np.rint((x - asm.box_lo) / asm.d - 0.5).astype(np.int64)
        out[info.name] = {tuple(r) for r in k}
    return out


def test_a_sphere_carves_its_sites_out_of_the_water(tmp_path):
    _, asm = assembled(scene_of(tmp_path, WATER, SPHERE))
    counts = {b.name: b.count for b in asm.bodies}
    # the sphere's sites, counted on the lattice: (k + 1/2) d within 0.03 m of the centre
    k = np.stack(np.meshgrid(*[np.arange(10)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    p = (k + 0.5) * 0.01
    n_sphere = int(np.sum(np.sum((p - 0.05) ** 2, axis=1) <= 0.03 ** 2 * (1 + 1e-12)))
    assert n_sphere > 50
    assert counts == {"water": 1000 - n_sphere, "sphere": n_sphere}
    # together they fill the water body's 10 x 10 x 10 lattice sites, each once
    sites = body_positions(asm)
    assert not sites["water"] & sites["sphere"]
    assert sites["water"] | sites["sphere"] == {tuple(r) for r in k}
    s = asm.state
    moving = slice(s.n_boundary, s.n)
    x, kind = s.x[moving], s.kind[moving]
    assert len(x) == 1000
    gap, _ = cKDTree(x[kind == Kind.SOLID]).query(x[kind == Kind.FLUID])
    assert gap.min() >= 0.99 * asm.d
    assert gap.min() == pytest.approx(asm.d, rel=1e-9)


def test_a_solid_partly_in_the_water_carves_only_what_it_shares(tmp_path):
    _, asm = assembled(scene_of(tmp_path, WATER, POST))
    counts = {b.name: b.count for b in asm.bodies}
    # the post: 2 x 2 x 6 sites, of which z layers 6..9 (2 x 2 x 4) lie in the water
    assert counts == {"water": 1000 - 16, "post": 24}


@pytest.mark.parametrize("order", [(WATER, SPHERE, POST), (SPHERE, WATER, POST),
                                   (POST, SPHERE, WATER)], ids=["wsp", "swp", "psw"])
def test_body_order_does_not_change_the_carving(tmp_path, order):
    _, ref = assembled(scene_of(tmp_path, WATER, SPHERE, POST, name="ref.toml"))
    _, asm = assembled(scene_of(tmp_path, *order))
    assert body_positions(asm) == body_positions(ref)
    assert ({b.name: b.count for b in asm.bodies}
            == {b.name: b.count for b in ref.bodies})
    assert sum(b.count for b in asm.bodies) == 1000 + 8  # the post's 8 sites in the air


def test_two_solids_overlapping_in_the_water_are_refused(tmp_path):
    other = SPHERE.replace('"sphere"', '"ball"', 1).replace("0.05, 0.05, 0.05",
                                                            "0.05, 0.05, 0.07")
    path = scene_of(tmp_path, WATER, SPHERE, other)
    with pytest.raises(SceneError, match=r"bodies\[2\]: body 'ball' overlaps body 'sphere' "
                                         r"\(\d+ shared particle sites\)"):
        assembled(path)


def test_two_fluids_overlapping_are_refused_where_a_solid_shares_the_sites(tmp_path):
    """A pond that overlaps the water only inside the sphere: each shared site is claimed
    by the sphere too, and the overlap is still found (bodies of one kind are compared)."""
    pond = """
    [[bodies]]
    name = "pond"
    material = "water"
    shape = "box"
    lower = [0.04, 0.04, 0.04]
    upper = [0.06, 0.06, 0.06]
    """
    path = scene_of(tmp_path, WATER, SPHERE, pond)
    with pytest.raises(SceneError, match=r"bodies\[2\]: body 'pond' overlaps body 'water' "
                                         r"\(8 shared particle sites\)"):
        assembled(path)


def test_a_fluid_wholly_inside_a_solid_is_refused(tmp_path):
    drop = """
    [[bodies]]
    name = "drop"
    material = "water"
    shape = "box"
    lower = [0.04, 0.04, 0.04]
    upper = [0.06, 0.06, 0.06]
    """
    with pytest.raises(SceneError, match=r"bodies\[1\]: fluid body 'drop' lies wholly "
                                         r"inside solid bodies"):
        assembled(scene_of(tmp_path, SPHERE, drop))


def test_carved_interface_has_rest_density_at_the_start(tmp_path):
    """Number density / rest density of the fluid within one support radius H of the
    sphere, against fluid farther than 2 H from the sphere, the walls and the surface."""
    big = HEAD.replace("particle_spacing = 0.01", "particle_spacing = 0.005")
    p = tmp_path / "fine.toml"
    small = SPHERE.replace("0.05, 0.05, 0.05", "0.035, 0.035, 0.035").replace(
        "radius = 0.03", "radius = 0.02")  # leaves room for fluid far from everything
    p.write_text(textwrap.dedent(big) + textwrap.dedent(WATER) + textwrap.dedent(small),
                 encoding="utf-8")
    scene, asm = assembled(p)
    Simulation(scene, asm).refresh_fields()
    s = asm.state
    moving = slice(s.n_boundary, s.n)
    x, kind = s.x[moving], s.kind[moving]
    ratio = s.density[moving] / s.rest_density[moving]
    H = asm.H
    to_wall = np.minimum(np.min(x - asm.box_lo, axis=1),
                         np.min([0.1, 0.1, 0.1] - x, axis=1))
    to_solid, _ = cKDTree(x[kind == Kind.SOLID]).query(x)
    fluid = kind == Kind.FLUID
    near = fluid & (to_solid < H + 1e-9) & (to_wall > H)
    far = fluid & (to_solid > 2 * H) & (to_wall > 2 * H)
    assert near.sum() > 100 and far.sum() > 100
    np.testing.assert_allclose(ratio[near], 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ratio[far], 1.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ratio[(kind == Kind.SOLID) & (to_wall > H)], 1.0, rtol=0,
                               atol=1e-9)
