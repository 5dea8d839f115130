"""Scene -> particles and every derived parameter a run needs (and ``validate`` prints).

Derived quantities (SI):

* ``d`` particle spacing [m], ``H = support_ratio * d`` support radius [m],
  ``h = H/2`` smoothing length [m] (the length in the time-step limits);
* ``delta0`` lattice kernel sum [1/m^3]; masses ``m = rho0 / delta0`` [kg] so that a lattice
  at rest has exactly its rest density (docs/physics.md (Kernel identities));
* speed of sound ``c`` [m/s]: given, ``sqrt(k)`` from a given stiffness, or
  ``speed_factor * expected_max_speed`` with the expected speed
  ``max(sqrt(2 |g| h_fluid), |initial velocities|)`` (free fall over the fluid's height);
* the first time step and the limit that sets it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .emitter import Emitter
from .physics.viscosity_paper import max_effective_viscosity
from .geometry import Lattice, sample_bodies
from .geometry.sampling import GeometryError
from .kernels import KERNEL_SETS, KernelSet, lattice_sum, period_box
from .physics.boundary_akinci2012 import akinci_volumes, flat_wall_calibration, sample_walls
from .physics.elasticity_paper import RestConfiguration, lame, p_wave_speed
from .scene import SceneError
from .state import Kind, ParticleState

BYTES_PER_PARTICLE = 140       # the ParticleState fields
BYTES_PER_NEIGHBOR = 4         # int32 neighbour index


@dataclass
class BodyInfo:
    name: str
    material: str
    kind: str
    count: int
    mass: float          # kg per particle
    rest_density: float  # kg/m^3


@dataclass
class Assembly:
    state: ParticleState
    kernels: KernelSet
    d: float
    H: float
    h: float
    delta0: float
    c: float | None
    c_source: str
    expected_max_speed: float | None
    nu_max: float
    wall_calibration: float
    bodies: list = field(default_factory=list)
    n_walls: int = 0
    box_lo: np.ndarray = None
    box_hi: np.ndarray = None
    walled: np.ndarray = None
    grid_lo: np.ndarray = None
    grid_hi: np.ndarray = None
    # the axes (0, 1, 2) on which the domain wraps around, and its periods for the pair
    # loops (kernels.period_box; all 0 where nothing wraps)
    periodic: tuple = ()
    box: np.ndarray = None
    rest: object = None             # elasticity_paper.RestConfiguration of all solids
    lame_lambda: np.ndarray = None  # Pa, per solid row
    lame_mu: np.ndarray = None      # Pa, per solid row
    p_wave_max: float = 0.0         # m/s, fastest elastic wave of any solid
    held: np.ndarray = None         # particle indices held at rest
    emitters: list = field(default_factory=list)
    neighbor_skin: float = 0.0      # Verlet skin of the neighbour search, in units of H

    def memory_bytes(self) -> int:
        """The run's memory at its largest: every emitter's budget emitted."""
        budget = sum(e.spec.max_particles for e in self.emitters)
        n = self.state.n + budget
        moving = n - self.state.n_boundary
        nbrs = 4.0 / 3.0 * math.pi * (self.H / self.d) ** 3 * 1.3
        # the neighbour search (neighbors/cell_list.py): the lists, the Verlet superset
        # ((1 + skin)^3 as many pairs, held twice: the superset and its filter rows, with
        # 25% slack each), the fixed-width search rows (at least 64 per query) and a copy
        # of the positions
        wide = nbrs * (1.0 + self.neighbor_skin) ** 3
        lists = moving * BYTES_PER_NEIGHBOR * (nbrs + 2.5 * wide + max(64.0, 1.25 * wide))
        lists += n * 24 if self.neighbor_skin > 0.0 else 0
        cells = np.prod(np.ceil((self.grid_hi - self.grid_lo)
                                / (self.H * (1.0 + self.neighbor_skin)))) * 8
        return int(n * BYTES_PER_PARTICLE + lists + cells)


def _speed_of_sound(scene, fluid_tops: list[float], floor_level: float, up):
    pr = scene.physics.pressure
    if pr is None:
        return None, "no pressure", None
    if pr.speed_of_sound is not None:
        return pr.speed_of_sound, "given", pr.expected_max_speed
    if pr.stiffness is not None:
        return math.sqrt(pr.stiffness), "sqrt(stiffness)", pr.expected_max_speed
    v = pr.expected_max_speed
    src = "expected_max_speed given"
    if v is None:
        g = float(np.linalg.norm(scene.simulation.gravity))
        height = max([t - floor_level for t in fluid_tops] + [0.0])
        v_fall = math.sqrt(2.0 * g * height)
        v_init = max([float(np.linalg.norm(b.velocity)) for b in scene.bodies] + [0.0])
        v_jet = max([e.speed + math.sqrt(2.0 * g * max(float(np.dot(e.center, up)) - floor_level,
                                                         0.0))
                     for e in scene.emitters] + [0.0])
        v = max(v_fall, v_init, v_jet)
        src = ("free fall sqrt(2 g h_fluid)" if v == v_fall else
               "initial velocity" if v == v_init else "jet speed + fall from the nozzle")
        if v <= 0.0:
            raise SceneError("", "physics.pressure.speed_of_sound",
                             "cannot derive the speed of sound: no gravity and no motion; "
                             "set speed_of_sound or expected_max_speed")
    return pr.speed_factor * v, f"{pr.speed_factor:g} x {v:.3g} m/s ({src})", v


def walled_faces(container) -> np.ndarray:
    """``walled[axis, side]`` (side 0 lower, 1 upper): which faces of the container are
    walls. A box has six, a floor one (z lower), ``none`` none; a periodic axis has
    neither walls nor open faces."""
    walled = np.ones((3, 2), dtype=np.bool_)
    if container.type == "floor":
        walled[:] = False
        walled[2, 0] = True
    elif container.type == "none":
        walled[:] = False
    walled[["xyz".index(a) for a in container.periodic]] = False
    return walled


def _check_nozzles(file, emitters, lo, hi, d: float, positions) -> None:
    """Refuse a nozzle whose particles would start in a wall, leave the container or start
    inside a body. Every particle is checked, not only the nozzle's centre: a disc
    reaching into a wall would pass ``validate`` and make ``run`` unstable at its first
    step, and a nozzle inside a body would inject particles into it.

    * Every particle of the disc, and of the layer one spacing ahead of it along the
      direction, must lie at least d/2 inside every face of the container, as a body's
      outermost particles do (the lattice sites ``lower + (k + 1/2) d``). The layer ahead
      refuses a nozzle on a face that points out through it.
    * A nozzle that starts at t = 0 must not have a disc particle inside a body (in the
      lattice cell of one of its particles: an overlap, as two bodies claiming one site
      are). Later nozzles are not checked: the bodies will have moved.
    """
    tol = 1e-9 * d
    inner_lo, inner_hi = lo + 0.5 * d - tol, hi - 0.5 * d + tol
    faces = ("x", "y", "z")
    bodies = np.concatenate(positions) if positions else np.zeros((0, 3))
    for k, em in enumerate(emitters):
        here = f"emitters[{k}]"
        checks = [(em.disc, "its disc"), (em.disc + d * em.direction,
                                          "the layer one spacing ahead of its disc")]
        for pts, what in checks:
            low = pts < inner_lo
            high = pts > inner_hi
            if low.any() or high.any():
                axis = int(np.argmax((low | high).any(axis=0)))
                side = "lower" if low[:, axis].any() else "upper"
                centre = np.asarray(em.spec.center, float)
                centre_out = bool((centre < inner_lo).any() or (centre > inner_hi).any())
                key = (f"{here}.center" if centre_out else
                       f"{here}.radius" if what == "its disc" else f"{here}.direction")
                raise SceneError(file, key,
                                 f"nozzle {em.spec.name!r}: {what} reaches within d/2 = "
                                 f"{0.5 * d:g} m of the container's {side} {faces[axis]} face "
                                 f"or beyond it; its particles would start in the wall or "
                                 f"outside (move the nozzle inward, shrink its radius or turn "
                                 f"it into the container)")
        if em.spec.start > 0.0 or not len(bodies):
            continue
        inside = _inside_bodies(em.disc, bodies, lo, d)
        if inside.any():
            p = em.disc[np.argmax(inside)]
            raise SceneError(file, f"{here}.center",
                             f"nozzle {em.spec.name!r} starts inside a body: "
                             f"{int(inside.sum())} of its {len(em.disc)} disc particles (e.g. "
                             f"at {np.round(p, 6).tolist()} m) lie in the volume of a body's "
                             f"particles (move the nozzle out of the bodies or give it a later "
                             f"start)")


def _inside_bodies(points, sites, lo, d: float) -> np.ndarray:
    """Which points lie inside the union of the lattice cells (edge d) of ``sites``, the
    particles of bodies at t = 0, which sit on the scene's lattice ``lo + (k + 1/2) d``. A
    point on a face between two claimed cells is inside; one on the union's outer surface
    is not (each of the 8 points 1e-9 d away diagonally must fall in a claimed cell)."""
    k = np.rint((sites - lo) / d - 0.5).astype(np.int64)
    base = k.min(axis=0) - 1
    dims = k.max(axis=0) - base + 2
    lin = lambda c: ((c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2])  # noqa: E731
    claimed = np.unique(lin(k - base))
    inside = np.ones(len(points), dtype=bool)
    for s in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
        c = np.floor((points + 1e-9 * d * s - lo) / d).astype(np.int64) - base
        ok = np.all((c >= 0) & (c < dims), axis=1)
        hit = np.zeros(len(points), dtype=bool)
        hit[ok] = np.isin(lin(c[ok]), claimed)
        inside &= hit
    return inside


def available_memory() -> int:
    """Physical memory of this machine [bytes]."""
    import os

    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 62


def estimate_particles(scene) -> float:
    """Particle count from the shapes' volumes (each clipped to the container: a body
    beyond it is refused by the sampler), the wall shell and the emitters' budgets, before
    any sampling. A mesh body counts as its container share at most, and a solid inside a
    fluid body is counted in both (an upper bound: it carves the fluid). A float: an absurd
    scene may need more particles than any integer type holds."""
    d = float(scene.simulation.particle_spacing)
    c = scene.container
    lo = np.asarray(c.lower, dtype=np.float64)
    hi = np.asarray(c.upper, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        n = (hi - lo) / d
        inside = float(np.prod(n))
        total = 0.0
        for b in scene.bodies:
            if b.shape == "box":
                box = np.clip(np.subtract(b.upper, b.lower), 0.0, hi - lo)
                total += float(np.prod(box / d))
            elif b.shape in ("sphere", "ellipsoid"):
                axes = np.full(3, b.radius) if b.shape == "sphere" else np.asarray(b.semi_axes)
                axes = np.minimum(np.asarray(axes, dtype=np.float64), hi - lo)
                total += 4.0 / 3.0 * math.pi * float(np.prod(axes / d))
            else:
                total += inside
        # prod(n + 2L) - prod(n), expanded (no cancellation of huge terms)
        L = 2.0 * c.layers
        shell = (L * (n[0] * n[1] + n[1] * n[2] + n[0] * n[2]) + L * L * float(n.sum())
                 + L ** 3)
        total += float(shell) + float(sum(e.max_particles for e in scene.emitters))
    return total if math.isfinite(total) else math.inf


def check_memory(scene, file="") -> None:
    """Refuse, before allocating, a scene that would not fit in 80% of this machine's memory."""
    sim = scene.simulation
    nbrs = 4.0 / 3.0 * math.pi * sim.support_ratio ** 3 * 1.3
    wide = nbrs * (1.0 + sim.neighbor_skin) ** 3  # as in Assembly.memory_bytes
    per = (BYTES_PER_PARTICLE + 24
           + BYTES_PER_NEIGHBOR * (nbrs + 2.5 * wide + max(64.0, 1.25 * wide)))
    need = estimate_particles(scene) * per
    have = available_memory()
    if need > 0.8 * have:
        amount = f"~{need / 2 ** 30:.3g} GiB" if math.isfinite(need) else "unbounded memory"
        raise SceneError(file, "simulation.particle_spacing",
                         f"the scene needs {amount}, more than 80% of the "
                         f"{have / 2 ** 30:.1f} GiB this machine has; use a larger spacing, "
                         f"a smaller container or smaller emitter budgets")


def assemble(scene, file="") -> Assembly:
    """Sample bodies and walls, calibrate masses and wall volumes, derive c and limits.

    Raises SceneError (with ``file``) for geometry that cannot be used.
    """
    check_memory(scene, file)
    sim = scene.simulation
    d = sim.particle_spacing
    H = sim.support_ratio * d
    kernels = KERNEL_SETS[sim.kernel]
    delta0 = lattice_sum(kernels.value, d, H)
    c = scene.container
    lo = np.asarray(c.lower, float)
    hi = np.asarray(c.upper, float)
    lattice = Lattice(origin=lo, spacing=d)
    cells = np.floor((hi - lo) / d + 1e-9).astype(np.int64)
    materials = {m.name: (i, m) for i, m in enumerate(scene.materials)}
    fluid = [materials[b.material][1].kind == "fluid" for b in scene.bodies]
    try:  # a solid inside a fluid body carves the fluid's particles out
        positions = sample_bodies(scene.bodies, lattice, cells, hi, fluid)
    except GeometryError as exc:
        raise SceneError(file, exc.key, exc.message) from None

    periodic = tuple("xyz".index(a) for a in c.periodic)
    walls = sample_walls(c.type, lo, hi, d, c.layers, periodic)
    cal = flat_wall_calibration(kernels.value, d, H, c.layers, delta0)
    vb = akinci_volumes(walls, kernels.value, H, lo, hi, periodic) * cal

    n_moving = sum(len(p) for p in positions)
    budget = sum(e.max_particles for e in scene.emitters)
    state = ParticleState(0, capacity=len(walls) + n_moving + budget)
    state.append(kind=np.full(len(walls), Kind.BOUNDARY, np.int8), body=np.full(len(walls), -1),
                 phase=np.full(len(walls), -1), x=walls, volume=vb, mass=np.ones(len(walls)),
                 rest_density=np.zeros(len(walls)), id=np.full(len(walls), -1))
    state.n_boundary = len(walls)
    infos = [None] * len(scene.bodies)  # in the scene's order
    fluid_tops = []
    up = -np.asarray(sim.gravity, float)
    up = up / np.linalg.norm(up) if np.linalg.norm(up) > 0 else np.array([0.0, 0.0, 1.0])
    floor_level = float(min(np.dot(corner, up) for corner in
                            np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3)))
    present = {}  # the materials that have particles, for the viscous limit
    # ids in the scene's body order. In an open container (floor, none) storage holds the
    # solids first, then the fluids, so that the storage tail is always fluid: a fluid
    # particle that leaves through an open face is compacted away without moving any
    # solid slot (ParticleState.remove_fluid). A box loses no particle and keeps the
    # scene's order (and so its sums' round-off).
    first_id = np.cumsum([0] + [len(p) for p in positions])
    order = list(range(len(scene.bodies)))
    if c.type != "box":
        order.sort(key=lambda b: fluid[b])
    for b in order:
        body, p = scene.bodies[b], positions[b]
        p = _cell_ordered(p, lo - (c.layers + 1) * d, H)
        mi, mat = materials[body.material]
        m = mat.density / delta0
        k = Kind.FLUID if mat.kind == "fluid" else Kind.SOLID
        present[mat.name] = mat
        ids = np.arange(first_id[b], first_id[b] + len(p), dtype=np.int32)
        state.append(kind=np.full(len(p), k, np.int8), body=np.full(len(p), b),
                     id=ids, phase=np.full(len(p), mi), x=p, v=np.tile(body.velocity, (len(p), 1)),
                     mass=np.full(len(p), m), rest_density=np.full(len(p), mat.density),
                     density=np.full(len(p), mat.density), volume=np.full(len(p), 1.0 / delta0),
                     viscosity=np.full(len(p), mat.density * mat.kinematic_viscosity))
        infos[b] = BodyInfo(body.name, mat.name, mat.kind, len(p), m, mat.density)
        if mat.kind == "fluid":
            fluid_tops.append(float(np.max(p @ up)) + 0.5 * d)
    state.next_id = int(first_id[-1])
    try:
        cs, src, vexp = _speed_of_sound(scene, fluid_tops, floor_level, up)
    except SceneError as exc:
        raise SceneError(file, exc.key, exc.message) from None
    if cs is not None and not (math.isfinite(cs) and cs > 0.0):
        raise SceneError(file, "physics.pressure.speed_of_sound",
                         f"the speed of sound would be {cs} m/s ({src}): it must be a finite "
                         f"positive number; give speed_of_sound")
    rest, lam, mu, cp, held = _solids(scene, state, kernels, H, delta0, file)
    if not math.isfinite(cp):
        k = next(i for i, m in enumerate(scene.materials) if m.kind == "solid")
        raise SceneError(file, f"materials[{k}].youngs_modulus",
                         "the elastic wave speed sqrt((lambda + 2 mu) / rho) is not finite: "
                         "the Young's modulus is too large for the density")
    emitters = [Emitter(e, len(scene.bodies) + k, materials[e.material], d, delta0,
                        scene.simulation.gravity, scene.simulation.gravity_ramp, H)
                for k, e in enumerate(scene.emitters)]
    _check_nozzles(file, emitters, lo, hi, d, positions)
    for e in scene.emitters:  # emitted fluid is stepped with its own viscosity too, so an
        # emitter-only fluid's viscosity counts in the viscous time-step limit
        present[e.material] = materials[e.material][1]
    # Eq. (7)'s pair viscosity (mu_a + mu_b) / 2 between materials: the largest material
    # nu alone would let a light particle next to heavy water blow up
    nu_max = max_effective_viscosity([m.density for m in present.values()],
                                     [m.density * m.kinematic_viscosity
                                      for m in present.values()])
    walled = walled_faces(c)
    margin = (c.layers + 1) * d
    return Assembly(state=state, kernels=kernels, d=d, H=H, h=0.5 * H, delta0=delta0, c=cs,
                    c_source=src, expected_max_speed=vexp, nu_max=nu_max,
                    wall_calibration=cal, bodies=infos, n_walls=len(walls),
                    box_lo=lo.copy(), box_hi=hi.copy(), walled=walled,
                    grid_lo=lo - margin, grid_hi=hi + margin, rest=rest, lame_lambda=lam,
                    lame_mu=mu, p_wave_max=cp, held=held, emitters=emitters,
                    neighbor_skin=scene.simulation.neighbor_skin, periodic=periodic,
                    box=period_box(lo, hi, periodic))


def _cell_ordered(p: np.ndarray, origin, H: float) -> np.ndarray:
    """The body's particles sorted by the H-sized cell they lie in (z, then y, then x, as the
    cell list numbers its cells), so that neighbours sit close together in memory."""
    cell = np.floor((p - origin) / H).astype(np.int64)
    return p[np.lexsort((p[:, 0], cell[:, 0], cell[:, 1], cell[:, 2]))]


def _solids(scene, state, kernels, H, delta0, file=""):
    """Rest configuration and Lamé parameters of every solid particle; held particles. A
    hold region that holds none of its body's particles is refused, not accepted
    silently as a clamp that clamps nothing."""
    solid = np.nonzero(state.kind == Kind.SOLID)[0]
    rest = lam = mu = None
    cp = 0.0
    held = np.zeros(0, dtype=np.int64)
    if len(solid) and scene.physics.elasticity is not None:
        rest = RestConfiguration(solid, state.body[solid], state.x[solid],
                                 np.full(len(solid), 1.0 / delta0), kernels.gradient, H,
                                 scene.physics.elasticity.kernel_correction)
        mats = scene.materials
        lam = np.empty(len(solid))
        mu = np.empty(len(solid))
        for mi, m in enumerate(mats):
            if m.kind != "solid":
                continue
            rows = state.phase[solid] == mi
            lam[rows], mu[rows] = lame(m.youngs_modulus, m.poisson_ratio)
            if rows.any():
                cp = max(cp, p_wave_speed(m.youngs_modulus, m.poisson_ratio, m.density))
    hold = []
    for b, body in enumerate(scene.bodies):
        if body.hold_lower is None:
            continue
        idx = np.nonzero(state.body == b)[0]
        p = state.x[idx]
        inside = np.all((p >= np.asarray(body.hold_lower)) & (p <= np.asarray(body.hold_upper)),
                        axis=1)
        if not inside.any():
            raise SceneError(file, f"bodies[{b}].hold_lower",
                             f"the hold region [{list(body.hold_lower)}, "
                             f"{list(body.hold_upper)}] m holds none of the {len(idx)} "
                             f"particles of body {body.name!r}")
        hold.append(idx[inside])
    if hold:
        held = np.concatenate(hold)
    return rest, lam, mu, cp, held
