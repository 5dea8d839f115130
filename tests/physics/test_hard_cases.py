"""Hard cases stay stable: extreme density ratios and stiffnesses, impacts, contact at
t = 0, degenerate particle sets, zero gravity and an over-large time-step cap.

Every case runs in-process (one Numba thread) and is sampled at ``samples`` times; at
each sample it must hold, for the moving particles:

* no NaN or infinity in a position or velocity;
* no particle outside the container box (the wall clamp keeps them inside; a particle
  beyond the wall sheet stops the run, which fails the case);
* bounded speed: ``max |v| <= speed_bound`` [m/s] (per case, from its free-fall height,
  initial and jet speeds, with a factor of 2 to 3 of room);
* bounded energy: with no emitter, the total energy ``KE + PE (gravity) + U_elastic +
  U_compression`` may not grow by more than ``energy_tol`` (default 2%) of the reference
  ``E_ref = M |g| L_z + E(0) - PE(0)`` (``L_z`` the container height); ``U_elastic`` is
  the St. Venant-Kirchhoff energy of the solids, ``U_compression = sum m c^2 (ln r + 1/r
  - 1)``, ``r = rho/rho0 > 1``, the linear EOS's internal energy (negative pressure is
  clamped, so an under-dense particle stores none). Viscosity only removes energy, so a
  stable run can only lose it;
* bounded density error: max compression ``rho/rho0 - 1`` of the fluid particles
  (``fluid_error``) and of the solid particles (``solid_error``), where a density pass
  runs.

The worst figures of every case are printed (``pytest -s tests/physics/test_hard_cases.py``).
The long versions are marked slow. The cases, their bounds and their figures:
docs/validation.md (Hard cases).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
import pytest
import tomli_w

from sphsolid.assemble import assemble
from sphsolid.scene import load_scene
from sphsolid.simulation import Simulation
from sphsolid.state import Kind
from sphsolid.step import Unstable

from _bench import bench_modules

(accuracy_cases,) = bench_modules("accuracy_cases")
perturb = accuracy_cases.perturb

G = 9.81


@pytest.fixture(autouse=True)
def one_thread():
    n = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(n)


# --------------------------------------------------------------------------- scene building
def water(density=1000.0, name="water", nu=1.0e-6):
    return {"name": name, "density": density, "kinematic_viscosity": nu}


def solid(density, E, name="solid", nu=0.3):
    return {"name": name, "kind": "solid", "density": density, "youngs_modulus": E,
            "poisson_ratio": nu}


def box(name, material, lower, upper, **kw):
    return {"name": name, "material": material, "shape": "box", "lower": list(lower),
            "upper": list(upper), **kw}


def boxes_around(name, material, outer, inner):
    """The boxes that fill ``outer`` minus ``inner`` (inner inside outer): up to 6."""
    (ox0, oy0, oz0), (ox1, oy1, oz1) = outer
    (ix0, iy0, iz0), (ix1, iy1, iz1) = inner
    parts = [((ox0, oy0, oz0), (ox1, oy1, iz0)), ((ox0, oy0, iz1), (ox1, oy1, oz1)),
             ((ox0, oy0, iz0), (ix0, oy1, iz1)), ((ix1, oy0, iz0), (ox1, oy1, iz1)),
             ((ix0, oy0, iz0), (ix1, iy0, iz1)), ((ix0, iy1, iz0), (ix1, oy1, iz1))]
    out = []
    for k, (lo, hi) in enumerate(parts):
        if all(h - l > 1e-12 for l, h in zip(lo, hi)):
            out.append(box(f"{name}{k}", material, lo, hi))
    return out


def scene_dict(materials, bodies, upper, lower=(0.0, 0.0, 0.0), d=0.02, gravity=(0, 0, -G),
               container="box", emitters=(), pressure=None, alpha=0.1, elasticity=None,
               viscosity=False, time_step=None, fps=100.0, end_time=1.0):
    physics = {"pressure": {"eos": "linear", **(pressure or {})}}
    if alpha:
        physics["artificial_viscosity"] = {"alpha": alpha}
    if viscosity:
        physics["viscosity"] = {}
    if elasticity or any(m.get("kind") == "solid" for m in materials):
        physics["elasticity"] = elasticity or {}
    sim = {"end_time": end_time, "fps": fps, "particle_spacing": d, "gravity": list(gravity)}
    if time_step:
        sim["time_step"] = time_step
    return {"simulation": sim,
            "container": {"type": container, "lower": list(lower), "upper": list(upper)},
            "materials": list(materials), "bodies": list(bodies), "emitters": list(emitters),
            "physics": physics}


# --------------------------------------------------------------------------- running
@dataclass
class Figures:
    samples: int = 0
    steps: int = 0
    max_speed: float = 0.0
    fluid_error: float = 0.0
    solid_error: float = 0.0
    energy_growth: float = -math.inf  # max (E(t) - E(0)) / E_ref
    nan: int = 0
    outside: int = 0
    dt_max: float = 0.0
    limits: dict = field(default_factory=dict)
    n_moving: int = 0


def energy(sim, g):
    """(total energy, its gravitational part) [J]: see the module docstring."""
    from sphsolid.physics.elasticity_paper import elastic_energy

    s = sim.state
    m = s.mass[s.moving]
    v = s.v[s.moving]
    x = s.x[s.moving]
    pe = -float(np.dot(m, x @ g))
    total = float(0.5 * np.dot(m, np.einsum("ij,ij->i", v, v))) + pe
    if "density" in sim.pass_names and sim.asm.c is not None:
        r = np.maximum(s.density[s.moving] / s.rest_density[s.moving], 1.0)
        total += float(np.dot(m, sim.asm.c ** 2 * (np.log(r) + 1.0 / r - 1.0)))
    if sim.asm.rest is not None:
        total += elastic_energy(sim.asm.rest, s.x, sim.asm.lame_lambda, sim.asm.lame_mu)
    return total, pe


def run_case(tmp_path, data, t_end, samples=10, edit=None, realisation=None):
    """Run the scene ``data`` to ``t_end``, sampling ``samples`` times; ``edit(asm)`` may
    change the assembled state before the run; ``realisation=seed`` runs round-off
    realisation ``seed`` of the case (``benchmarks/accuracy_cases.perturb``: the fluid
    renumbered at random within its cells, every moving particle displaced by at most
    1e-9 d). Returns (Figures, Simulation)."""
    p = tmp_path / "case.toml"
    p.write_text(tomli_w.dumps(data), encoding="utf-8")
    scene = load_scene(p)
    asm = assemble(scene, p)
    if edit is not None:
        edit(asm)
    sim = Simulation(scene, asm)
    if realisation is not None:
        perturb(sim, realisation, scene.simulation.particle_spacing)
    sim.refresh_fields()
    s = sim.state
    g = np.asarray(scene.simulation.gravity, dtype=np.float64)
    lz = scene.container.upper[2] - scene.container.lower[2]
    e0, pe0 = energy(sim, g)
    m_total = float(s.mass[s.moving].sum())
    e_ref = m_total * float(np.linalg.norm(g)) * lz + e0 - pe0
    fig = Figures()
    has_density = "density" in sim.pass_names
    lo, hi = asm.box_lo, asm.box_hi
    for k in range(1, samples + 1):
        sim.advance_to(t_end * k / samples)
        x, v = s.x[s.moving], s.v[s.moving]
        fig.samples += 1
        fig.nan = max(fig.nan, int((~np.all(np.isfinite(x) & np.isfinite(v), axis=1)).sum()))
        fig.outside = max(fig.outside, int(np.any((x < lo) | (x > hi), axis=1).sum()))
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        fig.max_speed = max(fig.max_speed, float(speed.max()))
        if has_density:
            err = s.density[s.moving] / s.rest_density[s.moving] - 1.0
            kind = s.kind[s.moving]
            if (kind == Kind.FLUID).any():
                fig.fluid_error = max(fig.fluid_error, float(err[kind == Kind.FLUID].max()))
            if (kind == Kind.SOLID).any():
                fig.solid_error = max(fig.solid_error, float(err[kind == Kind.SOLID].max()))
        if not asm.emitters and e_ref > 0.0:
            fig.energy_growth = max(fig.energy_growth, (energy(sim, g)[0] - e0) / e_ref)
    fig.steps = sim.steps
    fig.dt_max = sim.dt_stats["max"]
    fig.limits = dict(sim.dt_stats["limits"])
    fig.n_moving = s.n - s.n_boundary
    return fig, sim


#: The round-off realisations a long case runs (``run_case``'s ``realisation``).
REALISATIONS = (1, 2, 3, 4, 5)


def run_realisations(tmp_path, data, t_end, samples, seeds=REALISATIONS, edit_of=None):
    """Run round-off realisations ``seeds`` of a case (``edit_of(seed)``, where given,
    perturbs the assembled state instead); every one must stay finite and inside the box.
    Returns the median of each figure over them, and their figures.

    The largest compression, the largest speed and the energy growth of a chaotic flow are
    extremes of one trajectory: a change of the order of the neighbour sums alone moves
    them (the SIMD lane sums of ``kernels.PAIR_FASTMATH`` round differently on AVX2 and
    AVX-512 CPUs). One trajectory's extreme is one draw from their spread; the median over
    five realisations is a property of the case, on any CPU."""
    figs = []
    for seed in seeds:
        folder = tmp_path / f"realisation_{seed}"
        folder.mkdir()
        if edit_of is None:
            fig, _ = run_case(folder, data, t_end=t_end, samples=samples, realisation=seed)
        else:
            fig, _ = run_case(folder, data, t_end=t_end, samples=samples, edit=edit_of(seed))
        assert fig.nan == 0 and fig.outside == 0, f"realisation {seed}"
        figs.append(fig)
    med = Figures(samples=figs[0].samples, steps=int(np.median([f.steps for f in figs])),
                  max_speed=float(np.median([f.max_speed for f in figs])),
                  fluid_error=float(np.median([f.fluid_error for f in figs])),
                  solid_error=float(np.median([f.solid_error for f in figs])),
                  energy_growth=float(np.median([f.energy_growth for f in figs])),
                  dt_max=figs[0].dt_max, limits=figs[0].limits, n_moving=figs[0].n_moving)
    print("\nper realisation (fluid / solid compression, energy growth, max speed): "
          + ", ".join(f"{seed}: {f.fluid_error:.2%} / {f.solid_error:.2%}, "
                      f"{f.energy_growth:+.2%}, {f.max_speed:.2f} m/s"
                      for seed, f in zip(seeds, figs)))
    return med, figs


def check(name, fig, speed_bound, fluid_error=0.05, solid_error=0.05, energy_tol=0.02):
    growth = f"{fig.energy_growth:+.2%}" if math.isfinite(fig.energy_growth) else "n/a"
    print(f"\nhard case {name}: {fig.n_moving} particles, {fig.steps} steps, "
          f"max speed {fig.max_speed:.3g} m/s (bound {speed_bound:g}), fluid compression "
          f"{fig.fluid_error:.2%} (bound {fluid_error:.1%}), solid compression "
          f"{fig.solid_error:.2%} (bound {solid_error:.1%}), energy growth "
          f"{growth} of E_ref (bound {energy_tol:.0%}), dt max "
          f"{fig.dt_max:.3g} s, limits {fig.limits}")
    assert fig.nan == 0
    assert fig.outside == 0
    assert fig.max_speed <= speed_bound
    assert fig.fluid_error <= fluid_error
    assert fig.solid_error <= solid_error
    assert fig.energy_growth <= energy_tol


def free_fall(height):
    return math.sqrt(2.0 * G * height)


# --------------------------------------------------------------------------- density ratios
def solid_in_water(ratio, d=0.02):
    """A cube of density ratio ``ratio`` (solid : water) in the middle of a water tank
    0.2 x 0.2 x 0.2 m filled to 0.16 m; E = max(1e5 Pa, 300 rho) keeps the light solid's
    bulk compression under the water's pressure (1 kPa) near 1% and the heavy solid's
    P-wave speed (20 m/s) close to the water's speed of sound (17.7 m/s)."""
    rho = 1000.0 * ratio
    cube = ((0.06, 0.06, 0.06), (0.14, 0.14, 0.12))
    bodies = [box("cube", "solid", *cube)]
    bodies += boxes_around("water", "water", ((0.0, 0.0, 0.0), (0.2, 0.2, 0.16)), cube)
    return scene_dict([water(), solid(rho, max(1e5, 300.0 * rho))], bodies,
                      upper=(0.2, 0.2, 0.24), d=d)


def ratio_bounds(ratio):
    """Compression bounds: 5%, or for a heavy cube what WCSPH must carry by compressing
    the water under it: its weight, rho_s g h_s / (rho_w c^2), plus the water hammer of its
    landing, U / c, with U = sqrt(2 g' 0.06 m) after sinking 6 cm at the added-mass
    acceleration g' = g (r - 1) / (r + 1/2). With c = 17.7 m/s: 7.5% at 10:1, 24.8% at
    100:1 (18.7% of it the weight).

    Speed bound: 3 free-fall speeds from the tank's top (6.5 m/s), or, where the cube
    compresses the water more, the Bernoulli speed of water let out of the largest
    compression the case allows, sqrt(2 p / rho) with p = rho c^2 bound: c sqrt(2 bound)
    (12.5 m/s at 100:1). That is what the water trapped under a landing 100:1 cube does:
    single particles squeezed out along the floor at 2.8-7.3 m/s for an instant, the figure
    changing with round-off (neighbour order, skin 0 / 0.2 / 0.3 H: 3.5 / 7.3 / 2.8 m/s at
    t = 0.3 s, all at z < 1 cm), while the energy does not grow; a blow-up exceeds both.

    The long cases compare the median of five round-off realisations with these bounds.
    At 100:1 one realisation's largest fluid compression over 0.8 s spans 11.7-27.6% with
    AVX2 (realisations 1-17, median 17.8%) and 11.3-32.3% without SIMD (1-10): the
    water squeezed out under the landing cube. The medians of five (1-5, 6-10, 11-15)
    are 14.5-21.5%, inside the 24.8% bound; the energy changes by -0.07% in every one.
    At 10:1 every realisation gives 5.44% (bound 7.5%)."""
    c = 10 * free_fall(0.16)
    bound = 0.05
    if ratio > 1.0:
        load = 1000.0 * ratio * G * 0.06 / (1000.0 * c * c)
        landing = math.sqrt(2.0 * G * (ratio - 1.0) / (ratio + 0.5) * 0.06) / c
        bound = max(bound, load + landing)
    speed = max(3 * free_fall(0.24), c * math.sqrt(2.0 * bound))
    return {"fluid_error": bound, "solid_error": bound, "speed_bound": speed}


LIGHT_SOLID = pytest.mark.xfail(strict=True, reason=(
    "one speed of sound for every material: the light solid's pressure stiffness rho0 c^2 "
    "is 1/100 of the water's, so the water crowds into its kernel support until the "
    "solid's EOS pressure matches (nearest water 0.58 d from a solid particle at 1:100, "
    "1.00 d at 1:1): its number density reads 18% over rest at t = 0.04 s (bound 5%); "
    "the default keeps the paper's single c, multiphase = 'same_stiffness' fixes it"))


def test_light_solid_with_one_stiffness_for_all_materials(tmp_path):
    """The fix for LIGHT_SOLID: ``physics.pressure.multiphase = "same_stiffness"`` gives
    the 1:100 solid the water's stiffness rho_max c^2 (its sound speed is 10 c, the
    acoustic limit shrinks accordingly). Measured: 0.50 m/s, fluid 1.5%, solid 0.7%,
    energy +0.06% over 0.06 s."""
    data = solid_in_water(0.01)
    data["physics"]["pressure"]["multiphase"] = "same_stiffness"
    fig, _ = run_case(tmp_path, data, t_end=0.06, samples=3)
    check("solid in water 1:100, same_stiffness", fig, **ratio_bounds(0.01))


@pytest.mark.parametrize("ratio", [100.0, pytest.param(0.01, marks=LIGHT_SOLID)],
                         ids=["100:1", "1:100"])
def test_solid_in_fluid_extreme_density_ratio(tmp_path, ratio):
    t_end = 0.15 if ratio > 1 else 0.06  # the light solid's P-wave speed is 116 m/s
    fig, _ = run_case(tmp_path, solid_in_water(ratio), t_end=t_end, samples=3)
    check(f"solid in water {ratio:g}:1", fig, **ratio_bounds(ratio))


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [100.0, 10.0, 1.0, 0.1,
                                   pytest.param(0.01, marks=LIGHT_SOLID)],
                         ids=["100:1", "10:1", "1:1", "1:10", "1:100"])
def test_solid_in_fluid_density_ratios_long(tmp_path, ratio):
    t_end = 0.8 if ratio >= 0.1 else 0.3  # the 1:100 solid fails by 0.04 s (xfail)
    fig, _ = run_realisations(tmp_path, solid_in_water(ratio), t_end=t_end,
                              samples=int(20 * t_end))
    check(f"solid in water {ratio:g}:1 ({t_end:g} s), median of {len(REALISATIONS)} "
          f"realisations", fig, **ratio_bounds(ratio))


def two_fluids(ratio, d=0.02, interface=None):
    """Water below, a fluid ``ratio`` times lighter above, at rest in a closed box;
    ``interface`` sets ``physics.pressure.interface`` (default: the scene default, mean)."""
    light = water(1000.0 / ratio, name="light", nu=1.0e-5)
    bodies = [box("water", "water", (0, 0, 0), (0.2, 0.2, 0.1)),
              box("light", "light", (0, 0, 0.1), (0.2, 0.2, 0.2))]
    pressure = {"interface": interface} if interface else None
    return scene_dict([water(), light], bodies, upper=(0.2, 0.2, 0.2), d=d, viscosity=True,
                      pressure=pressure)


LIGHT_FLUID = pytest.mark.xfail(strict=True, reason=(
    "Eq. (6)'s mean pair pressure (P_i + P_j)/2, the default: the water's pressure noise at "
    "the interface (a few hundred Pa) acts at full weight on 1 kg/m^3 particles, whose "
    "stiffness rho0 c^2 is 392 Pa: the pressure acceleration of a light particle next to "
    "the water reaches 1.6e3 m/s^2 by t = 0.01 s (12.7 m/s^2 density-weighted), and the "
    "light fluid at rest 11.5 m/s and 27% compression in 0.15 s (bound 5.9 m/s, 5%); "
    "physics.pressure.interface = 'density_weighted' fixes it (test_two_fluids_1_to_1000); "
    "multiphase = 'same_stiffness' does not (420-431 m/s in 0.15 s with either interface: "
    "the artificial viscosity's one c = 19.8 m/s under-damps a light fluid whose sound speed "
    "is then 31.6 c; with alpha = 2 it stays below 0.03 m/s with either interface)"))


@LIGHT_FLUID
def test_two_fluids_1_to_1000_with_the_mean_pair_pressure(tmp_path):
    fig, _ = run_case(tmp_path, two_fluids(1000.0), t_end=0.15, samples=5)
    check("two fluids 1:1000, mean pair pressure", fig, speed_bound=3 * free_fall(0.2))


def test_two_fluids_1_to_1000(tmp_path):
    """The fix for LIGHT_FLUID: Adami, Hu & Adams 2013's density-weighted pair pressure
    (``physics.pressure.interface = "density_weighted"``, pressure_wcsph.py): a water
    particle's pressure enters its pair with a light one at weight rho_l / (rho_l + rho_w).
    Measured: 0.49 m/s, fluid 2.3%, energy +0.43% over 0.15 s."""
    fig, _ = run_case(tmp_path, two_fluids(1000.0, interface="density_weighted"), t_end=0.15,
                      samples=5)
    check("two fluids 1:1000, density-weighted", fig, speed_bound=3 * free_fall(0.2))


# Fluid compression over 1 s in round-off realisations 1-5, built for the host's AVX2 /
# without SIMD (NUMBA_CPU_NAME=generic): 1:10 2.63% / 2.63-2.98%; 1:10 density-weighted
# 2.22-2.89% / 2.22-2.82%; 1:100 density-weighted 4.29% in every one of 1-5 on both
# builds; 1:100 with the mean pair pressure 5.01-7.17% (median 5.78%) / 4.57-6.33% (median
# 5.08%), its single runs moving with the order of the neighbour sums alone. The bounds
# are 5%, and 7% for 1:100 with the mean pair pressure: at least 15% above the largest
# median measured, and far below the 27% of the 1:1000 case's failure (LIGHT_FLUID).
# The unperturbed lattice is one more realisation, and an unlucky one: 1:100
# density-weighted reaches 5.94% there with AVX2 and 4.29% without SIMD. 1:100
# density-weighted is not stable from every start: realisation 9 blows up with AVX2 (light
# fluid at 12.6 m/s, 53% compression, energy x 4 by 1 s; 5.58% without SIMD), the other 29
# of 30 realisations (1-20 with AVX2, 1-10 without SIMD) stay at 4.29-5.58%.
ROUNDOFF_SPREAD_BOUND = {(100.0, None): 0.07}


@pytest.mark.slow
@pytest.mark.parametrize("ratio, interface", [
    (10.0, None), (100.0, None),
    (10.0, "density_weighted"), (100.0, "density_weighted")],
    ids=["1:10", "1:100", "1:10-density-weighted", "1:100-density-weighted"])
def test_two_fluids_long(tmp_path, ratio, interface):
    fig, _ = run_realisations(tmp_path, two_fluids(ratio, interface=interface), t_end=1.0,
                              samples=20)
    check(f"two fluids 1:{ratio:g} (1 s, interface {interface or 'mean'}), median of "
          f"{len(REALISATIONS)} realisations", fig,
          speed_bound=3 * free_fall(0.2),
          fluid_error=ROUNDOFF_SPREAD_BOUND.get((ratio, interface), 0.05))


# 1:1000 with the density-weighted interface, 1 s, is fragile. Started from the lattice
# with every moving particle displaced by at most 1e-9 d (uniform, per seed), 2 of 21
# realizations blow up with strict left-to-right neighbour sums (seeds 8 and 20: light
# fluid at 15.6-16.5 m/s, 53-55% compression, energy x 420-460; the light particles near
# the side walls speed up from 0.1 m/s to about 1.4 m/s over 0.6 s, then mix into the
# water from t = 0.8 s) and 1 of 16 with the SIMD lane sums of kernels.PAIR_FASTMATH
# (seed 8: 58%); the others stay within 2.4-6.8% and +0.79% energy. The unperturbed
# lattice is one more realization (3.27% strict, 6.75% and +2.15% with lane sums), so a
# bound on it alone tested the luck of one rounding. Tested instead: a typical
# realization (the median over five seeds within the bounds) and, as a known limit, the
# seed that blows up.
def perturbed(seed, amplitude=1e-9, d=0.02):
    def edit(asm):
        s = asm.state
        rng = np.random.default_rng(seed)
        s.x[s.n_boundary:s.n] += amplitude * d * rng.uniform(-1.0, 1.0, (s.n - s.n_boundary, 3))
    return edit


@pytest.mark.slow
def test_two_fluids_long_1_to_1000_typical_realization(tmp_path):
    med, _ = run_realisations(tmp_path, two_fluids(1000.0, interface="density_weighted"),
                              t_end=1.0, samples=20, edit_of=perturbed)
    check("two fluids 1:1000 (1 s, density_weighted), median of 5 perturbed starts", med,
          speed_bound=3 * free_fall(0.2))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "1:1000 fluids at rest with the density-weighted interface are not stable over 1 s from "
    "every start: from the lattice displaced by 1e-9 d (seed 8) the light fluid reaches "
    "16.5 m/s and 55% compression (58% with SIMD lane sums); 2 of 21 seeds blow up"))
def test_two_fluids_long_1_to_1000_every_realization(tmp_path):
    fig, _ = run_case(tmp_path, two_fluids(1000.0, interface="density_weighted"), t_end=1.0,
                      samples=20, edit=perturbed(8))
    check("two fluids 1:1000 (1 s, density_weighted), seed 8", fig,
          speed_bound=3 * free_fall(0.2))


# --------------------------------------------------------------------------- stiffness
def block_on_floor(E, drop=0.0, d=0.02):
    """A 0.12 x 0.12 x 0.06 m block of density 1000 on (or ``drop`` m above) the floor.

    The floor holds a solid through the solid's EOS pressure (c = 10 m/s here), so a block
    landing at 0.9 m/s (Mach 0.09) crowds its bottom layer against the wall particles:
    the compression bound of these cases is 25%."""
    bodies = [box("block", "solid", (0.04, 0.04, drop), (0.16, 0.16, drop + 0.06))]
    return scene_dict([solid(1000.0, E)], bodies, upper=(0.2, 0.2, 0.2), d=d,
                      pressure={"speed_of_sound": 10.0})


@pytest.mark.parametrize("E", [1e3, 1e8], ids=["E=1e3", "E=1e8"])
def test_soft_and_stiff_solid_dropped_on_the_floor(tmp_path, E):
    fig, sim = run_case(tmp_path, block_on_floor(E, drop=0.04), t_end=0.12, samples=6)
    check(f"block E = {E:g} Pa dropped 4 cm", fig, speed_bound=3 * free_fall(0.2),
          solid_error=0.25)
    if E >= 1e8:
        assert "elastic" in fig.limits  # the adaptive step followed the P-wave speed


@pytest.mark.slow
@pytest.mark.parametrize("E", [1e3, 1e4, 1e5, 1e6, 1e7, 1e8])
def test_stiffness_range_long(tmp_path, E):
    fig, _ = run_case(tmp_path, block_on_floor(E, drop=0.04), t_end=0.5, samples=10)
    check(f"block E = {E:g} Pa dropped 4 cm (0.5 s)", fig, speed_bound=3 * free_fall(0.2),
          solid_error=0.25)


# --------------------------------------------------------------------------- impact
def jet_on_block(speed=10.0, d=0.02):
    bodies = [box("block", "solid", (0.06, 0.06, 0.0), (0.18, 0.18, 0.06))]
    tap = {"name": "tap", "material": "water", "center": [0.12, 0.12, 0.18],
           "direction": [0.0, 0.0, -1.0], "radius": 0.03, "speed": speed,
           "max_particles": 4000}
    return scene_dict([water(), solid(2000.0, 1e6)], bodies, upper=(0.24, 0.24, 0.24),
                      d=d, emitters=[tap], container="floor")


def test_fast_jet_impact(tmp_path):
    """A 10 m/s jet from 12 cm above hits an elastic block (rho v^2 = 100 kPa)."""
    fig, sim = run_case(tmp_path, jet_on_block(), t_end=0.04, samples=4)
    check("10 m/s jet on a block", fig, speed_bound=2 * (10.0 + free_fall(0.24)),
          fluid_error=0.3, solid_error=0.3)
    s = sim.state
    # the mass flux rho0 pi R^2 v for 0.04 s, appended once per period (up to a disc late)
    e = sim.asm.emitters[0]
    due = e.rest_density * np.pi * e.spec.radius ** 2 * e.spec.speed * 0.04 / e.mass
    assert due - len(e.disc) <= e.emitted <= due + 1
    fluid = s.kind[s.moving] == Kind.FLUID
    assert s.x[s.moving][fluid, 2].min() < 0.09  # the jet reached the block's top (6 cm)


@pytest.mark.slow
def test_fast_jet_impact_long(tmp_path):
    fig, _ = run_case(tmp_path, jet_on_block(), t_end=0.3, samples=15)
    check("10 m/s jet on a block (0.3 s)", fig, speed_bound=2 * (10.0 + free_fall(0.24)),
          fluid_error=0.3, solid_error=0.3)


# --------------------------------------------------------------------------- contact at t = 0
def test_bodies_touching_a_wall_and_each_other(tmp_path):
    """Two elastic blocks that share a face, the first against the x = 0 wall and both on
    the floor, under a water layer: contact from the first step."""
    bodies = [box("a", "solid", (0.0, 0.0, 0.0), (0.08, 0.2, 0.06)),
              box("b", "solid", (0.08, 0.0, 0.0), (0.16, 0.2, 0.06)),
              box("water", "water", (0.0, 0.0, 0.06), (0.2, 0.2, 0.1)),
              box("water_side", "water", (0.16, 0.0, 0.0), (0.2, 0.2, 0.06))]
    data = scene_dict([water(), solid(1500.0, 2e5)], bodies, upper=(0.2, 0.2, 0.2))
    fig, sim = run_case(tmp_path, data, t_end=0.1, samples=5)
    check("blocks touching a wall and each other", fig, speed_bound=3 * free_fall(0.2))
    s = sim.state
    a = s.n_boundary + np.nonzero(s.body[s.moving] == 0)[0]
    b = s.n_boundary + np.nonzero(s.body[s.moving] == 1)[0]
    # they did not pass through each other or the wall
    assert s.x[a, 0].max() < s.x[b, 0].min() + 0.5 * 0.02
    assert s.x[a, 0].min() >= 0.0


# --------------------------------------------------------------------------- degenerate sets
def test_isolated_particles(tmp_path):
    """A lone fluid particle and a lone solid particle (a body of one lattice site: no
    elastic neighbour, a rank-0 correction matrix) fall 10 cm onto the floor."""
    bodies = [box("drop", "water", (0.04, 0.04, 0.1), (0.06, 0.06, 0.12)),
              box("grain", "solid", (0.14, 0.14, 0.1), (0.16, 0.16, 0.12))]
    data = scene_dict([water(), solid(2000.0, 1e5)], bodies, upper=(0.2, 0.2, 0.2),
                      pressure={"speed_of_sound": 15.0})
    fig, sim = run_case(tmp_path, data, t_end=0.3, samples=10)
    assert fig.n_moving == 2
    check("isolated particles", fig, speed_bound=3 * free_fall(0.2), fluid_error=0.5,
          solid_error=0.5)
    assert sim.state.x[sim.state.moving, 2].max() < 0.05  # both landed


def test_tiny_droplet(tmp_path):
    """A 7-particle droplet (radius d) falls 10 cm onto the floor."""
    bodies = [{"name": "drop", "material": "water", "shape": "sphere",
               "center": [0.11, 0.11, 0.13], "radius": 0.021}]
    data = scene_dict([water()], bodies, upper=(0.2, 0.2, 0.2), pressure={"speed_of_sound": 15.0})
    fig, _ = run_case(tmp_path, data, t_end=0.3, samples=10)
    assert fig.n_moving == 7
    check("tiny droplet", fig, speed_bound=3 * free_fall(0.2), fluid_error=0.5)


def test_one_particle_thick_fluid_sheet(tmp_path):
    """A water sheet one particle thick falls 4 cm onto the floor."""
    bodies = [box("film", "water", (0.02, 0.02, 0.04), (0.18, 0.18, 0.06))]
    data = scene_dict([water()], bodies, upper=(0.2, 0.2, 0.2),
                      pressure={"speed_of_sound": 15.0})
    fig, _ = run_case(tmp_path, data, t_end=0.2, samples=10)
    check("one-particle-thick water sheet", fig, speed_bound=3 * free_fall(0.2),
          fluid_error=0.25)


def test_one_particle_thick_elastic_sheet(tmp_path):
    """An elastic sheet one particle thick (its correction matrix has rank 2) falls 4 cm
    onto the floor: it must keep its shape and gain no energy. A correction matrix that
    is inverted as if it had full rank reads the sheet as strained at rest (E_nn = -1/2,
    4.3 J of elastic energy): it then grows to 1.18x in its plane and moves at 2.6 m/s
    with no gravity."""
    bodies = [box("sheet", "solid", (0.02, 0.02, 0.04), (0.18, 0.1, 0.06))]
    data = scene_dict([solid(1000.0, 1e5)], bodies, upper=(0.2, 0.2, 0.2),
                      pressure={"speed_of_sound": 15.0})
    fig, sim = run_case(tmp_path, data, t_end=0.2, samples=10)
    s = sim.state
    x0 = sim.asm.rest.X[:, :2]
    extent0 = x0.max(axis=0) - x0.min(axis=0)
    extent = s.x[s.moving, :2].max(axis=0) - s.x[s.moving, :2].min(axis=0)
    print(f"\nsheet in-plane extent {extent} m (rest {extent0} m)")
    check("one-particle-thick elastic sheet", fig, speed_bound=3 * free_fall(0.2),
          solid_error=0.25)
    np.testing.assert_allclose(extent, extent0, rtol=0.05)


def fluid_block_on_solid():
    bodies = [box("slab", "solid", (0.0, 0.0, 0.0), (0.2, 0.2, 0.04)),
              box("water", "water", (0.04, 0.04, 0.04), (0.16, 0.16, 0.12))]
    return scene_dict([water(), solid(2000.0, 1e5)], bodies, upper=(0.2, 0.2, 0.2))


def test_coincident_particles(tmp_path):
    """Particles put exactly on top of others after assembly (the sampler never makes
    them): a water particle on a water particle, one on a solid particle, three on one
    site. r = 0 pairs have a zero kernel gradient; nothing may divide by it."""
    def edit(asm):
        s = asm.state
        water_idx = s.n_boundary + np.nonzero(s.body[s.moving] == 1)[0]
        slab = s.n_boundary + np.nonzero(s.body[s.moving] == 0)[0]
        top = slab[np.argmax(s.x[slab, 2])]
        s.x[water_idx[1]] = s.x[water_idx[0]]
        s.x[water_idx[2]] = s.x[top]
        s.x[water_idx[4]] = s.x[water_idx[3]]
        s.x[water_idx[5]] = s.x[water_idx[3]]
        assert np.array_equal(s.x[water_idx[5]], s.x[water_idx[3]])

    fig, _ = run_case(tmp_path, fluid_block_on_solid(), t_end=0.1, samples=5, edit=edit)
    check("coincident particles", fig, speed_bound=3 * free_fall(0.2), fluid_error=0.2,
          solid_error=0.2)


def test_particles_exactly_on_cell_faces(tmp_path):
    """The water block moved (up, and along x and y, by less than a cell) so that one of its
    lattice planes lies exactly on a cell face of the neighbour grid in each axis: particles
    on faces, edges and a corner of cells."""
    from sphsolid.neighbors import CellList

    on_face = {}

    def edit(asm):
        s = asm.state
        cl = CellList(asm.grid_lo, asm.grid_hi, asm.H)
        water_idx = s.n_boundary + np.nonzero(s.body[s.moving] == 1)[0]
        for a in range(3):
            # shift the block up (+) until its lowest lattice plane lies on the next face
            faces = cl.lo[a] + cl.cell_size * np.arange(cl.dims[a] + 1)
            p0 = s.x[water_idx, a].min()
            f = faces[np.searchsorted(faces, p0)]
            s.x[water_idx, a] += f - p0
            plane = np.abs(s.x[water_idx, a] - f) < 1e-9
            s.x[water_idx[plane], a] = f
            on_face[a] = int(plane.sum())
            # the cell list puts them exactly on the boundary of two cells
            assert float((f - cl.lo[a]) * cl.inv_cell) == round((f - cl.lo[a]) * cl.inv_cell)

    fig, _ = run_case(tmp_path, fluid_block_on_solid(), t_end=0.1, samples=5, edit=edit)
    print(f"particles moved onto cell faces per axis: {on_face}")
    assert all(v > 0 for v in on_face.values())
    check("particles on cell faces", fig, speed_bound=3 * free_fall(0.2), fluid_error=0.1)


# --------------------------------------------------------------------------- zero gravity
def test_zero_gravity_collisions(tmp_path):
    """No gravity: two water drops collide head-on at 1 m/s each and an elastic ball flies
    into a wall at 2 m/s. Kinetic energy can only be lost."""
    bodies = [{"name": "left", "material": "water", "shape": "sphere",
               "center": [0.07, 0.1, 0.1], "radius": 0.04, "velocity": [1.0, 0.0, 0.0]},
              {"name": "right", "material": "water", "shape": "sphere",
               "center": [0.17, 0.1, 0.1], "radius": 0.04, "velocity": [-1.0, 0.0, 0.0]},
              {"name": "ball", "material": "solid", "shape": "sphere",
               "center": [0.12, 0.1, 0.24], "radius": 0.04, "velocity": [0.0, 0.0, 2.0]}]
    data = scene_dict([water(), solid(1000.0, 1e5)], bodies, upper=(0.24, 0.2, 0.32),
                      gravity=(0.0, 0.0, 0.0))
    fig, sim = run_case(tmp_path, data, t_end=0.1, samples=10)
    check("zero gravity", fig, speed_bound=3 * 2.0, fluid_error=0.1, solid_error=0.1)
    s = sim.state
    ball = s.n_boundary + np.nonzero(s.body[s.moving] == 2)[0]
    assert s.v[ball, 2].mean() < 1.0  # the ball reached the lid and was slowed or bounced


# --------------------------------------------------------------------------- time step
def test_time_step_cap_far_above_the_stable_step(tmp_path):
    """time_step.max = 10 s on a collapsing water column: the adaptive rule must cap every
    step at the acoustic limit (the run would explode at the cap)."""
    bodies = [box("column", "water", (0.0, 0.0, 0.0), (0.08, 0.2, 0.16))]
    data = scene_dict([water()], bodies, upper=(0.24, 0.2, 0.2),
                      time_step={"max": 10.0, "min": 1e-9})
    fig, sim = run_case(tmp_path, data, t_end=0.15, samples=5)
    check("time_step.max = 10 s", fig, speed_bound=3 * free_fall(0.2))
    c, h = sim.asm.c, sim.asm.h
    assert fig.dt_max <= sim.rule.cfl * h / c * (1 + 1e-12)  # the acoustic limit at v = 0
    assert "max" not in fig.limits


@pytest.mark.slow  # validates every shipped scene and runs one: ~10 s of the default suite's 5 minutes
def test_validate_and_run_name_the_key_for_the_failing_density_ratios(tmp_path, capsys):
    """The two cases that fail with the default keys (LIGHT_FLUID, LIGHT_SOLID above) are
    pointed out by ``sphsolid validate`` and ``sphsolid run`` with the key that fixes them;
    the same scenes with that key, the passing ratios and the shipped scenes get no note."""
    from pathlib import Path

    from sphsolid.cli import main

    def notes(data, name):
        p = tmp_path / f"{name}.toml"
        p.write_text(tomli_w.dumps(data), encoding="utf-8")
        assert main(["validate", str(p)]) == 0
        return [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("note")]

    light_fluid = two_fluids(1000.0)
    (note,) = notes(light_fluid, "f1000")
    assert "1:1e+03" in note and 'interface = "density_weighted"' in note
    light_fluid["physics"]["pressure"]["interface"] = "density_weighted"
    assert notes(light_fluid, "f1000w") == []
    assert notes(two_fluids(100.0), "f100") == []
    light_solid = solid_in_water(0.01)
    (note,) = notes(light_solid, "s100")
    assert "'solid' is 100 times lighter" in note and '"same_stiffness"' in note
    light_solid["physics"]["pressure"]["multiphase"] = "same_stiffness"
    assert notes(light_solid, "s100s") == []
    assert notes(solid_in_water(0.1), "s10") == []
    scenes = Path(__file__).resolve().parents[2] / "scenes"
    for p in sorted(scenes.glob("*.toml")):
        assert main(["validate", str(p)]) == 0
        assert "note" not in capsys.readouterr().out, p.name
    # run says it too, once, before the first frame
    p = tmp_path / "run.toml"
    light_fluid["physics"]["pressure"]["interface"] = "mean"
    light_fluid["simulation"]["end_time"] = 0.002
    p.write_text(tomli_w.dumps(light_fluid), encoding="utf-8")
    assert main(["run", str(p), "--out", str(tmp_path / "out"), "--threads", "1"]) == 0
    err = capsys.readouterr().err
    assert err.count('note: fluids') == 1
