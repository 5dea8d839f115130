"""Does the surface-tension force of a drop follow its shape? The l = 2 check on a relaxed
sphere, which ``tests/test_validation_surface_tension.py`` also makes (it imports
``surface_q`` and ``l2_displacements`` from here).

    PYTHONPATH=. NUMBA_NUM_THREADS=1 python benchmarks/rayleigh_diagnostics.py [--Rd 10]

1. Relaxes a water drop (``scenes/droplet.toml`` made a sphere, nu = 1e-4 m^2/s, no
   particle shifting) for 0.4 s, as ``tests/test_validation_surface_tension.py`` does.
2. Moves its particles by the l = 2 displacement of r = R (1 + eps P2) (z axis) and by
   its radial and tangential parts alone, and prints the generalised l = 2 force of the
   surface-tension passes, Q = sum_i F_i . (-x, -y, 2z), as a multiple of Rayleigh's
   stiffness K = 2 sigma 4 pi R^2 (4/5) (Q = -K eps for a sphere of area
   4 pi R^2 (1 + 2/5 eps^2)). A force that depends on the shape only gives Q = -K eps for
   the full and the radial displacement and 0 for the tangential part, which leaves the
   sphere a sphere.

A force that follows the packing of the outer layer (its particles per unit area) instead
of the shape weakens where a displacement spreads the layer and strengthens where it
bunches it; during an oscillation the packing lags the shape, so such a force has a part
in phase with the mode's velocity and feeds the mode. The tangential part measures that
dependence. ``--uncapped-volume`` computes the colour volumes as m/rho instead of
min(m/rho, m/rho0), to show what the cap at the rest volume does to it. ``--model``
picks the surface-tension model. Prints only.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sphsolid.assemble import assemble  # noqa: E402
from sphsolid.scene.loader import load_scene  # noqa: E402
from sphsolid.simulation import Simulation  # noqa: E402

R = 0.01
SIGMA = 0.0728


def sphere_scene(Rd: float, nu: float):
    sc = load_scene(ROOT / "scenes" / "droplet.toml", [f"simulation.particle_spacing={R / Rd}",
                                                       f"materials[0].kinematic_viscosity={nu}"])
    body = dataclasses.replace(sc.bodies[0], shape="sphere", semi_axes=None, radius=R)
    return dataclasses.replace(sc, bodies=(body,),
                               physics=dataclasses.replace(sc.physics, particle_shifting=None))


def relaxed_sphere(Rd: float, end: float = 0.4) -> np.ndarray:
    sc = sphere_scene(Rd, 1e-4)
    sim = Simulation(sc, assemble(sc))
    sim.refresh_fields()
    sim.advance_to(end)
    s = sim.state
    x = s.x.copy()  # in id order (storage is renumbered in cell order at frame starts)
    x[s.n_boundary:] = s.x[s.moving][s.id_order()]
    return x


def surface_q(sim) -> float:
    """Q of the surface-tension passes alone at the current positions."""
    s = sim.state
    by_name = {p.name: p for p in sim.passes}
    for name in ("neighbors", "density", "eos"):
        by_name[name].run(sim)
    s.force[:] = 0.0
    for name in ("surface_normal", "surface_curvature", "surface_tension"):
        if name in by_name:
            by_name[name].run(sim)
    X = s.x - s.x.mean(axis=0)
    return float(np.sum(s.force * X * np.array([-1.0, -1.0, 2.0])))


#: Rayleigh's l = 2 stiffness: Q = -K eps for the radial displacement eps r P2(cos theta)
K_RAYLEIGH = 2 * SIGMA * 4 * math.pi * R * R * 0.8


def l2_displacements(x0: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The l = 2 flow map's displacement of the points ``x0`` about their centroid, split
    into its radial part ``eps r P2(cos theta) e_r`` and its tangential part
    ``-1.5 eps r sin(theta) cos(theta) e_theta`` (the latter keeps a sphere a sphere)."""
    X = x0 - x0.mean(axis=0)
    r = np.linalg.norm(X, axis=1)
    ct = X[:, 2] / r
    st = np.sqrt(np.maximum(1.0 - ct * ct, 0.0))
    phi = np.arctan2(X[:, 1], X[:, 0])
    e_r = X / r[:, None]
    e_t = np.stack([ct * np.cos(phi), ct * np.sin(phi), -st], axis=1)
    xi_r = eps * r * (1.5 * ct * ct - 0.5)   # eps r P2(cos theta)
    xi_t = -1.5 * eps * r * st * ct          # the l = 2 flow map's tangential part
    return xi_r[:, None] * e_r, xi_t[:, None] * e_t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--Rd", type=float, default=10.0)
    ap.add_argument("--model", default="paper_eq10", choices=("paper_eq10", "mueller2003"))
    ap.add_argument("--uncapped-volume", action="store_true",
                    help="experiment: colour volumes V = m/rho, without surface_tension_paper's "
                         "cap at the rest volume (the relaxation still uses the cap)")
    args = ap.parse_args(argv)
    x0 = relaxed_sphere(args.Rd)
    sc = sphere_scene(args.Rd, 1e-6)
    sc = dataclasses.replace(sc, physics=dataclasses.replace(
        sc.physics, surface_tension=dataclasses.replace(sc.physics.surface_tension,
                                                        model=args.model)))
    if args.uncapped_volume:
        import sphsolid.step as step_module

        def uncapped(nb, volume, mass, rest_density, out):
            out[:] = volume

        step_module.colour_volume = uncapped  # an experiment only: the pass looks it up here
    asm = assemble(sc)
    sim = Simulation(sc, asm)
    s = sim.state
    K = K_RAYLEIGH
    print(f"{args.model}{' (uncapped colour volumes)' if args.uncapped_volume else ''}, "
          f"relaxed sphere R/d = {args.Rd:g}, {len(x0)} particles; "
          f"Rayleigh K = {K:.3e} N m")
    for eps in (0.02, -0.02, 0.05, -0.05):
        radial, tangential = l2_displacements(x0, eps)
        for name, xi in (("full", radial + tangential), ("radial", radial),
                         ("tangential", tangential)):
            s.x[:] = x0 + xi
            q = surface_q(sim)
            print(f"  eps {eps:+.2f} {name:10s}: Q = {q:+.3e} N m = {q / (K * eps):+.2f} K eps "
                  f"(Rayleigh: {'-1' if name != 'tangential' else ' 0'} K eps)")


if __name__ == "__main__":
    main()
