"""The scene format: every parameter's unit, default and bounds, in one place.

Each section is a frozen dataclass; each field carries its unit, bounds, choices and a
one-line description in ``metadata`` (built with :func:`param`). The loader in
``loader.py`` reads only this description, so adding a parameter here is all it takes to
make it parsed, range-checked, documented by ``sphsolid keys`` and written to the resolved
``scene.toml``.

Units are SI: m, s, kg, kg/m^3, Pa, m/s, m^2/s.
"""
from __future__ import annotations

from dataclasses import MISSING, dataclass, field
from typing import Optional, Tuple

Vec3 = Tuple[float, float, float]


def param(default=MISSING, *, unit: str = "", doc: str = "", lo=None, hi=None,
          lo_open: bool = False, choices: tuple | None = None, default_factory=MISSING):
    """A scene parameter: ``lo``/``hi`` are inclusive bounds unless ``lo_open``."""
    meta = {"unit": unit, "doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open,
            "choices": choices}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


def section(cls, doc: str = ""):
    return field(default_factory=cls, metadata={"doc": doc, "section": True})


# --------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class TimeStep:
    """Adaptive time step: the minimum of every active limit (docs/physics.md (Time step))."""

    cfl: float = param(0.4, doc="acoustic CFL number: dt <= cfl * h / (c + v_max), h = H/2",
                       lo=0.0, hi=1.0, lo_open=True)
    flow_cfl: float = param(0.4, doc="dfsph's flow CFL number: dt <= flow_cfl * d / v_max, "
                                     "d the particle spacing", lo=0.0, hi=1.0, lo_open=True)
    force_factor: float = param(0.25, doc="body-force limit: dt <= f * sqrt(h / a_max)",
                                lo=0.0, hi=1.0, lo_open=True)
    viscous_factor: float = param(0.125, doc="viscous limit: dt <= f * h^2 / nu_max",
                                  lo=0.0, hi=1.0, lo_open=True)
    capillary_factor: float = param(
        0.25, doc="capillary limit: dt <= f * sqrt(rho_min h^3 / (2 pi sigma_max))",
        lo=0.0, hi=1.0, lo_open=True)
    max: float = param(5e-3, unit="s", doc="largest step ever taken (caps every rule)",
                       lo=0.0, lo_open=True)
    min: float = param(1e-8, unit="s",
                       doc="a step below this means the run went unstable: it stops",
                       lo=0.0, lo_open=True)


@dataclass(frozen=True)
class Simulation:
    end_time: float = param(1.0, unit="s", doc="simulated time", lo=0.0, lo_open=True)
    fps: float = param(30.0, unit="1/s", doc="frames written per simulated second",
                       lo=0.0, hi=10000.0, lo_open=True)
    particle_spacing: float = param(0.02, unit="m", doc="lattice spacing d of all bodies",
                                    lo=1e-5, hi=10.0)
    support_ratio: float = param(2.0, doc="kernel support radius H in units of d",
                                 lo=1.5, hi=4.0)
    kernel: str = param("cubic", doc="kernel set: value / gradient / Laplacian",
                        choices=("cubic", "mueller2003"))
    density_model: str = param(
        "number_density",
        doc="number_density: the paper's Eq. (5), rho_i = m_i sum_j W_ij; "
            "standard: Eq. (1), rho_i = sum_j m_j W_ij",
        choices=("number_density", "standard"))
    gravity: Vec3 = param((0.0, 0.0, -9.81), unit="m/s^2", doc="gravitational acceleration")
    gravity_ramp: float = param(0.0, unit="s",
                                doc="gravity rises smoothly from 0 over this time (0: at once)",
                                lo=0.0)
    threads: int = param(0, doc="Numba threads (0: all cores)", lo=0, hi=1024)
    neighbor_skin: float = param(
        0.2, doc="Verlet skin of the neighbour search in units of H: the cell search runs "
        "again only once a particle has moved skin H / 2; the lists, and so the results, are "
        "the same for any value (0: search every step)", lo=0.0, hi=2.0)
    neighbor_patch: float = param(
        0.03125, doc="while at most this share of the moving particles has moved skin H / 2 "
        "since the last cell search, their lists are patched instead of searching every cell "
        "again; the lists, and so the results, are the same pairs for any value (0: search "
        "at once)", lo=0.0, hi=1.0)
    cell_order: bool = param(
        True, doc="renumber the fluid particles in cell order at every frame start, so that "
        "neighbours sit close in memory (a speed-up only: frames list particles by id)")
    time_step: TimeStep = section(TimeStep, "time-step rule")


@dataclass(frozen=True)
class Output:
    dir: str = param("out", doc="output folder (overridden by --out)")
    particles: bool = param(True, doc="write OUT/particles/frame_NNNNN.vtu per frame")


@dataclass(frozen=True)
class Render:
    """The camera of ``sphsolid render``: by default it frames the container from the
    front right, 30 degrees round and 25 up; ``eye`` places it instead."""

    azimuth: float = param(30.0, unit="deg", doc="camera bearing from the -y side, towards "
                                                  "+x", lo=-360.0, hi=360.0)
    elevation: float = param(25.0, unit="deg", doc="camera height above the horizon",
                             lo=-89.0, hi=89.0)
    angle: float = param(40.0, unit="deg", doc="horizontal field of view", lo=1.0,
                         hi=170.0)
    eye: Optional[Vec3] = param(None, unit="m", doc="camera position (unset: far enough "
                                                    "back to frame the container)")
    look_at: Optional[Vec3] = param(None, unit="m", doc="point the camera looks at "
                                                        "(unset: the framed box's centre)")


# --------------------------------------------------------------------------- materials
@dataclass(frozen=True)
class Material:
    name: str = param(doc="name that bodies refer to")
    kind: str = param("fluid", doc="fluid, or solid: a dense fluid held to elastic "
                                   "deformation (paper §3.2)", choices=("fluid", "solid"))
    density: float = param(1000.0, unit="kg/m^3", doc="rest density rho0",
                           lo=0.0, hi=1e6, lo_open=True)
    kinematic_viscosity: float = param(1e-6, unit="m^2/s",
                                       doc="nu; Eq. (7) uses mu = rho0 * nu", lo=0.0, hi=100.0)
    youngs_modulus: Optional[float] = param(None, unit="Pa", doc="solid: Young's modulus E",
                                            lo=0.0, hi=1e12, lo_open=True)
    poisson_ratio: float = param(0.3, doc="solid: Poisson's ratio", lo=0.0, hi=0.49)
    surface_tension: float = param(
        0.0, unit="N/m", doc="coefficient sigma against empty space (water: 0.0728); "
                             "needs [physics.surface_tension]", lo=0.0, hi=100.0)
    color: Optional[Vec3] = param(
        None, doc="render: colour as [r, g, b], each 0 to 1, of a solid (opaque) or the "
                  "tint of a fluid (default: a palette colour per solid, a pale blue "
                  "tint per fluid)")


@dataclass(frozen=True)
class Body:
    name: str = param(doc="body name (used for output and messages)")
    material: str = param(doc="name of a [[materials]] entry")
    shape: str = param(doc="geometry", choices=("box", "sphere", "ellipsoid", "mesh"))
    lower: Optional[Vec3] = param(None, unit="m", doc="box: lower corner")
    upper: Optional[Vec3] = param(None, unit="m", doc="box: upper corner")
    center: Optional[Vec3] = param(None, unit="m", doc="sphere: centre")
    radius: Optional[float] = param(None, unit="m", doc="sphere: radius", lo=0.0, lo_open=True)
    semi_axes: Optional[Vec3] = param(None, unit="m", doc="ellipsoid: semi-axes along x, y, z "
                                                          "(centre: center)")
    file: Optional[str] = param(None, doc="mesh: closed OBJ/STL/PLY file, relative to the scene")
    scale: float = param(1.0, doc="mesh: uniform scale applied first", lo=0.0, lo_open=True)
    translate: Vec3 = param((0.0, 0.0, 0.0), unit="m", doc="mesh: offset applied after scale")
    velocity: Vec3 = param((0.0, 0.0, 0.0), unit="m/s", doc="initial velocity")
    hold_lower: Optional[Vec3] = param(None, unit="m",
                                       doc="solid: particles in [hold_lower, hold_upper] stay at "
                                           "rest (a clamped support)")
    hold_upper: Optional[Vec3] = param(None, unit="m", doc="solid: see hold_lower")


@dataclass(frozen=True)
class Emitter:
    """A nozzle: a disc of particles pushed out at ``speed`` along ``direction``."""

    name: str = param(doc="emitter name")
    material: str = param(doc="name of a fluid [[materials]] entry")
    center: Vec3 = param(unit="m", doc="centre of the nozzle disc")
    radius: float = param(unit="m", doc="nozzle radius", lo=0.0, lo_open=True)
    speed: float = param(unit="m/s", doc="jet speed", lo=0.0, hi=1000.0, lo_open=True)
    max_particles: int = param(doc="particle budget of this emitter", lo=1, hi=100_000_000)
    direction: Vec3 = param((0.0, 0.0, -1.0), doc="direction of the jet (normalised)")
    start: float = param(0.0, unit="s", doc="time the jet opens", lo=0.0)
    stop: float = param(1e30, unit="s", doc="time the jet closes", lo=0.0)
    pattern: str = param("staggered", choices=("staggered", "layers"),
                         doc="staggered: each disc particle leaves at its own time, with "
                             "the exact mass flux rho pi radius^2 speed and the inflow of "
                             "a jet that gravity stretches; layers: whole disc layers one "
                             "spacing apart at the set speed (docs/physics.md (Emitters))")


SHAPE_KEYS = {"box": {"lower", "upper"}, "sphere": {"center", "radius"},
              "ellipsoid": {"center", "semi_axes"},
              "mesh": {"file", "scale", "translate"}}


@dataclass(frozen=True)
class Container:
    type: str = param("box", doc="box: closed glass box of walls; floor: a floor only, "
                                 "the rest of the box bounds the domain; none: no walls "
                                 "(zero-gravity drops), the box only bounds the domain. "
                                 "Fluid that crosses a bound that is not a wall leaves "
                                 "the run (run.json outflow); a solid is held there",
                      choices=("box", "floor", "none"))
    lower: Vec3 = param((0.0, 0.0, 0.0), unit="m", doc="inner lower corner")
    upper: Vec3 = param((1.0, 1.0, 1.0), unit="m", doc="inner upper corner")
    layers: int = param(2, doc="layers of Akinci boundary particles", lo=1, hi=4)
    periodic: Tuple[str, ...] = param(
        default_factory=tuple,
        doc="axes on which the domain wraps around, of \"x\", \"y\", \"z\": a particle "
            "that leaves through one face comes back through the opposite one, and "
            "particles near one face see those near the other. Not along a wall (any "
            "axis of a box, z of a floor); not with emitters or surface tension; the "
            "length along it a whole number of particle spacings, over 2 H")


# --------------------------------------------------------------------------- physics
@dataclass(frozen=True)
class Pressure:
    """The pressure: WCSPH, paper Eq. (6), with the EOS of the paper or Tait's, or DFSPH."""

    model: str = param("wcsph", doc="wcsph: the equation of state below (the paper); dfsph: "
                       "an implicit divergence-free and constant-density solve each step "
                       "(Bender & Koschier 2015, 2017; not in the paper)",
                       choices=("wcsph", "dfsph"))
    density_tolerance: float = param(
        1e-4, doc="dfsph: the mean compression (rho* - rho0) / rho0 the constant-density "
                  "solve stops at", lo=1e-7, hi=0.1)
    divergence_tolerance: float = param(
        1e-4, doc="dfsph: the mean density change per step |dt Drho/Dt| / rho0 the "
                  "divergence-free solve stops at", lo=1e-7, hi=0.1)
    max_iterations: int = param(
        100, doc="dfsph: sweeps each solve may take; beyond them the constant-density "
                 "solve halves the step, and stops the run (exit 4) below "
                 "simulation.time_step.min", lo=2, hi=100000)
    eos: str = param("linear", doc="linear: P = k (rho - rho0) (paper); "
                                   "tait: P = B ((rho/rho0)^gamma - 1)",
                     choices=("linear", "tait"))
    speed_of_sound: Optional[float] = param(
        None, unit="m/s", doc="c; default speed_factor * expected_max_speed",
        lo=0.0, lo_open=True)
    stiffness: Optional[float] = param(
        None, unit="m^2/s^2", doc="linear EOS k (= c^2); excludes speed_of_sound",
        lo=0.0, lo_open=True)
    expected_max_speed: Optional[float] = param(
        None, unit="m/s", doc="default: max(sqrt(2 g h_fluid), initial speeds, each "
        "emitter's speed + sqrt(2 g h_nozzle))",
        lo=0.0, lo_open=True)
    speed_factor: float = param(10.0, doc="c = speed_factor * expected_max_speed "
                                          "(10 keeps density errors near 1%)", lo=1.0, hi=1000.0)
    tait_exponent: float = param(7.0, doc="gamma of the Tait EOS", lo=1.0, hi=15.0)
    multiphase: str = param(
        "same_sound_speed", doc="same_sound_speed: every material has c (the paper; a "
        "light material's bulk modulus rho0 c^2 [Pa] is small); same_stiffness: every "
        "material has the bulk modulus rho_max c^2 [Pa] (light ones get a faster sound speed "
        "and a smaller dt). Stiffness here is a bulk modulus in Pa, not the stiffness "
        "key's k = c^2 in m^2/s^2",
        choices=("same_sound_speed", "same_stiffness"))
    interface: str = param(
        "mean", doc="pair pressure between two fluids of different density: mean: "
        "(P_i + P_j)/2 (paper Eq. 6); density_weighted: (rho0_j P_i + rho0_i P_j)/(rho0_i + "
        "rho0_j) (Adami, Hu & Adams 2013, Eq. 7), for ratios of 1:100 and beyond (1:1000 "
        "is unstable with mean). Pairs of equal density and pairs with a solid always use "
        "the mean",
        choices=("mean", "density_weighted"))
    negative_pressure: str = param(
        "clamp", doc="clamp: P >= 0 (no tensile instability at free surfaces); allow: signed P",
        choices=("clamp", "allow"))


@dataclass(frozen=True)
class Viscosity:
    """Physical viscosity, paper Eq. (7), mu from each material's kinematic viscosity."""

    model: str = param("paper_eq7", doc="viscosity model", choices=("paper_eq7",))


@dataclass(frozen=True)
class ArtificialViscosity:
    """Monaghan (1992) artificial viscosity, for shocks and WCSPH noise."""

    model: str = param("monaghan1992", doc="artificial viscosity model",
                       choices=("monaghan1992",))
    alpha: float = param(0.02, doc="alpha; effective nu = alpha h c / 10", lo=0.0, hi=2.0)


@dataclass(frozen=True)
class Elasticity:
    """Elastic forces inside solid bodies, paper Eq. (4) (see physics/elasticity_paper.py)."""

    model: str = param("paper_eq4", doc="Green strain, St. Venant-Kirchhoff stress, "
                                        "energy-consistent force", choices=("paper_eq4",))
    kernel_correction: bool = param(True, doc="Peer 2018 corrected kernel gradients (exact "
                                              "for affine motion, rotations included)")


@dataclass(frozen=True)
class SurfaceTensionPair:
    """Interfacial tension between two materials (Young: cos theta = (s_solid - s_pair)/s_fluid)."""

    materials: Tuple[str, str] = param(doc="the two [[materials]] names")
    coefficient: float = param(unit="N/m", doc="interfacial tension sigma of the pair",
                               lo=0.0, hi=100.0)


@dataclass(frozen=True)
class SurfaceTension:
    """Surface tension, paper Eqs. (8)-(12): the paper's model or Müller 2003's."""

    model: str = param("paper_eq10", doc="paper_eq10: density-weighted colour gradient "
                                         "(Eq. 10) and reproducing-divergence curvature "
                                         "(Eq. 12); mueller2003: colour-field CSF (Eq. 8)",
                       choices=("paper_eq10", "mueller2003"))
    normal_threshold: float = param(
        0.3, doc="a particle has a surface normal where |grad C| h exceeds this "
                  "(h = H/2; the outer layer of a free surface: 0.5-1.5)", lo=0.0, hi=10.0)
    curvature_smoothing: bool = param(
        True, doc="paper_eq10: Shepard-average the curvature over each particle's "
                  "neighbours with a normal (damps particle-scale noise)")
    normal_smoothing: bool = param(
        True, doc="paper_eq10: take the curvature of the Shepard-averaged normals "
                  "(a particle-scale rough surface otherwise reads as curved)")
    pairs: Tuple[SurfaceTensionPair, ...] = param(
        default_factory=tuple, doc="[[physics.surface_tension.pairs]]: interfacial "
                                   "tensions (paper_eq10 only; unlisted pairs: 0)")


@dataclass(frozen=True)
class ParticleShifting:
    """Particle shifting, Lind et al. 2012 (physics/particle_shifting_lind2012.py): a
    deviation from the paper that keeps the fluid's particle arrangement uniform."""

    model: str = param("lind2012", doc="Fickian shift dr = -D grad C, tangential only "
                                       "near a free surface", choices=("lind2012",))
    coefficient: float = param(0.1, doc="D / h^2 per step (h = H/2); 0.5 throws particles "
                                        "off a drop at R/d = 6", lo=0.0, hi=1.0, lo_open=True)
    surface_threshold: float = param(
        0.3, doc="a particle is in the outer layer where |grad C| h exceeds this; it and "
                 "its neighbours shift only along the surface", lo=0.0, hi=10.0)
    max_shift: float = param(0.1, doc="largest shift of one step, in h", lo=0.0, hi=1.0,
                             lo_open=True)


@dataclass(frozen=True)
class TransportVelocity:
    """Transport-velocity formulation, Adami, Hu & Adams 2013
    (physics/transport_velocity_adami2013.py): a low-dissipation option, not in the paper,
    for flows without a free surface."""

    model: str = param("adami2013", doc="particles move with v + dt a_b, a_b the push of "
                                        "a background pressure; its momentum is added",
                       choices=("adami2013",))
    background_pressure: Optional[float] = param(
        None, unit="Pa", doc="p_b; default rho0 c^2 of the densest fluid (Adami et al.'s "
                             "choice)", lo=0.0, lo_open=True)


@dataclass(frozen=True)
class DeltaSph:
    """delta-SPH (physics/density_delta_sph.py): the density integrated in time by the
    continuity equation of Eq. (5), with Molteni & Colagrossi 2009's density diffusion and
    Fourtakas et al. 2019's hydrostatic correction; not in the paper."""

    model: str = param("molteni2009", doc="continuity density with the diffusion term "
                                          "delta h c sum_j psi_ij . grad W_ij V_j",
                       choices=("molteni2009",))
    coefficient: float = param(0.1, doc="delta, the diffusion's weight (0.1 as in "
                                        "DualSPHysics); 0 integrates the continuity "
                                        "equation alone", lo=0.0, hi=1.0)
    hydrostatic_correction: bool = param(
        True, doc="diffuse the density's departure from hydrostatic balance only "
                  "(Fourtakas et al. 2019), so that a resting column keeps its profile")


@dataclass(frozen=True)
class Physics:
    pressure: Optional[Pressure] = param(
        None, doc="[physics.pressure]: the pressure (WCSPH, or DFSPH)")
    viscosity: Optional[Viscosity] = param(None, doc="[physics.viscosity]: Eq. (7)")
    artificial_viscosity: Optional[ArtificialViscosity] = param(
        None, doc="[physics.artificial_viscosity]")
    elasticity: Optional[Elasticity] = param(None, doc="[physics.elasticity]: Eq. (4)")
    surface_tension: Optional[SurfaceTension] = param(
        None, doc="[physics.surface_tension]: Eqs. (8)-(12)")
    particle_shifting: Optional[ParticleShifting] = param(
        None, doc="[physics.particle_shifting]: Lind et al. 2012 (not in the paper)")
    transport_velocity: Optional[TransportVelocity] = param(
        None, doc="[physics.transport_velocity]: Adami et al. 2013 (not in the paper)")
    delta_sph: Optional[DeltaSph] = param(
        None, doc="[physics.delta_sph]: the continuity density with delta-SPH diffusion "
                  "(not in the paper); use it with negative_pressure = \"allow\"")


@dataclass(frozen=True)
class Scene:
    simulation: Simulation = section(Simulation)
    output: Output = section(Output)
    render: Render = section(Render)
    container: Container = section(Container)
    materials: Tuple[Material, ...] = param(default_factory=tuple, doc="[[materials]]")
    bodies: Tuple[Body, ...] = param(default_factory=tuple, doc="[[bodies]]")
    emitters: Tuple[Emitter, ...] = param(default_factory=tuple, doc="[[emitters]]")
    physics: Physics = section(Physics)
