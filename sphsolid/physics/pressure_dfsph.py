"""Implicit pressure: divergence-free SPH (DFSPH), Bender & Koschier 2015, "Divergence-free
smoothed particle hydrodynamics", SCA 2015, and 2017, "Divergence-free SPH for
incompressible and viscous fluids", IEEE TVCG 23(3):1193 (their Algorithms 1-3).

Not in the paper, which uses WCSPH (``pressure_wcsph``). Each step holds two solves:

* the **divergence-free solve** (after the density, before the non-pressure forces): a
  pressure impulse ``Q_i`` [Pa s] whose velocity change makes the density's rate of change
  zero, ``R_i(v + dv(Q)) = 0``;
* the **constant-density solve** (once the time step is known, before the integration):
  the pressure ``P_i`` [Pa] whose force makes the predicted density ``rho_i + dt R_i(v* +
  dt a(P))`` equal ``rho0_i``, where ``v* = v + dt F/m`` holds every other force. Its force
  is added to the accumulator, so the integrator's ``v += dt F/m`` applies it.

**Density.** The density and its rate are those of the scene's density model, the
paper's Eq. (5) by default, so the solid particles take part as a dense fluid, as they do
in WCSPH (the paper's unified model, §3.2), and the Akinci walls enter both. For the
number density (``c_ij = m_i``; the standard density of Eq. (1) has ``c_ij = m_j``):

    rho_i  = sum_j c_ij W_ij + rho0_i sum_b V_b W_ib,
    R_i(u) = sum_j c_ij (u_i - u_j) . grad W_ij + rho0_i sum_b V_b u_i . grad W_ib,

``R`` being the exact time derivative of the summed density (``tests/unit/test_dfsph.py``
checks it against a finite difference).

**Pressure force.** *Departure from Eq. (6).* The force is the one whose work is the
pressure's work on the particles' volumes, ``dE = -sum_i P_i dV_i`` with ``V_i = m_i /
rho_i``: ``F_k = -sum_i P_i (m_i / rho_i^2) d rho_i / d x_k``, that is

    F_i = -sum_j (c_ij S_i P_i + c_ji S_j P_j) grad W_ij - rho0_i S_i P_i sum_b V_b grad W_ib,
    S_i = m_i / rho_i^2,

which for the number density is ``-sum_j (V_i^2 P_i + V_j^2 P_j) grad W_ij`` (Adami, Hu &
Adams' volume form; the symmetric ``P/rho^2`` form of standard SPH for Eq. (1)), and at
walls Akinci et al. 2012's ``-rho0_i V_b P_i / rho_i^2 m_i grad W`` (no mirror factor 2).
Within a fluid it matches Eq. (6)'s ``-V_i sum_j V_j (P_i + P_j) grad W_ij`` to within
``V_i - V_j``; it is antisymmetric in i, j, so momentum is conserved exactly whatever the
residual. Why not Eq. (6): the solve's matrix ``A_ij = R_i(a(P e_j))`` is then ``-J M^-1
J^T S`` (J the density's Jacobian), similar to a symmetric positive semi-definite one, so
the Jacobi sweeps below converge; with Eq. (6) and its mirrored walls it is not, and in
tests/physics/test_validation.py's dam-break slab (four particles between glass walls)
the sweeps diverge after about 100 iterations at every relaxation tried (0.25, 0.5).

**Sweeps.** Both solves are relaxed Jacobi iterations, ``P_i <- P_i + omega (rho*_i -
rho0_i) / (dt^2 K_i)`` with ``omega = 0.5``, as SPlisHSPlasH's DFSPH iterates. ``K_i``
is the exact diagonal of ``-A / dt^2`` for this force and density (``J M^-1 J^T S``'s),

    K_i = |D_i|^2 / rho_i^2 + (m_i / rho_i^2) sum_j c_ij^2 |grad W_ij|^2 / m_j,
    D_i = d rho_i / d x_i = sum_j c_ij grad W_ij + rho0_i sum_b V_b grad W_ib,

Bender & Koschier's factor ``alpha_i`` (``rho_i / alpha_i``) for this density and force.
The pressure is clamped at zero, so that a free surface, where the kernel deficiency gives
``rho < rho0``, bears none. The divergence impulse is signed where a particle is
surrounded (at least 60% of a full lattice's neighbours: 20 of 33 at H = 2 d, the count
below which SPlisHSPlasH skips a particle's divergence) and clamped at zero elsewhere, so
that the solve removes expansion as well as compression inside the fluid and only
compression near a surface (SPlisHSPlasH's DFSPH corrects compression only, everywhere,
and nothing at particles with fewer than 20 neighbours). Both solves start from the last
step's values (warm start, kept in the state's ``pressure`` and ``impulse`` fields, so a
resumed run continues bit for bit), except for particles that are not surrounded, which
start from zero.

**Convergence.** A solve stops after at least two sweeps (one for the divergence solve)
once its mean error over the moving particles is at most its tolerance: the compression
``max(rho*_i - rho0_i, 0) / rho0_i`` for ``density_tolerance``, and ``|dt R_i| / rho0_i``,
the density change the remaining divergence makes in one step (its compression only where
a particle is not surrounded), for ``divergence_tolerance``. A constant-density solve that
reaches ``max_iterations`` halves the step and solves again from the pressure reached (the
error it must remove falls as dt^2); the next step may grow to twice the step again only
once the sweeps converge within a quarter of the cap. Where even a step below
``simulation.time_step.min`` does not converge the run stops (``Unstable``, exit 4). A
divergence solve that reaches the cap keeps its impulse and the run goes on: the density
error its remaining divergence makes over the coming step is what that step's
constant-density solve removes (it starts from ``rho + dt R(v*)``). Each frame's record
counts such steps and halvings.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import PAIR_FASTMATH, grad_factor, minimum_image
from .density import DENSITY_MODELS, NUMBER_DENSITY
from .effect import Buffers, Effect, Pass, Unstable

#: the pair gradients the sweeps reuse are stored in single precision: the sweeps stream
#: them from memory twice each, and the force and the rate read the same stored values,
#: so the force stays the rate's exact adjoint (the diagonal, made in double precision,
#: differs from theirs by about 1e-7)
GRAD_DTYPE = np.float32
#: the relaxation of the Jacobi sweeps (SPlisHSPlasH's DFSPH uses 0.5)
OMEGA = 0.5
#: the fewest sweeps each step applies, whatever the warm start's error: the constant-
#: density solve's (SPlisHSPlasH's minimum of two) and the divergence solve's. Without
#: them a warm start within tolerance is kept as it is, and the pressure drifts in the
#: smooth modes the mean error hardly sees (measured: the hydrostatic tank's bins at up to
#: +6.2% without them, -3.1 .. +0.3% with them; the test's bound is 5%)
MIN_SWEEPS = 2
MIN_SWEEPS_DIVERGENCE = 1
#: a particle with at least this share of a full lattice's neighbours is surrounded: its
#: divergence impulse is signed (20 of 33 at H = 2 d in 3-D: the count below which
#: SPlisHSPlasH leaves a particle out of its divergence solve)
SURROUNDED = 0.6


def lattice_neighbours(H: float, d: float) -> int:
    """Neighbours within the support H of a particle inside a lattice of spacing d."""
    m = int(math.ceil(H / d))
    r = np.arange(-m, m + 1) * d
    gx, gy, gz = np.meshgrid(r, r, r, indexing="ij")
    dist = np.sqrt(gx * gx + gy * gy + gz * gz)
    return int(np.count_nonzero((dist < H) & (dist > 0.0)))


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def pair_gradients(model, kid, H, nb, x, mass, rest_density, density, volume, start, index,
                   box, grad, diag, count, scale):
    """For every moving particle (index ``q = i - nb``): ``grad[k]`` = grad_i W_ij of each
    of its pairs k (the sweeps reuse them), ``diag[q]`` = K_i, ``count[q]`` = its
    neighbours within the support (walls included, itself not) and ``scale[i]`` = S_i =
    m_i / rho_i^2."""
    n = x.shape[0]
    number = model == NUMBER_DENSITY
    for q in prange(n - nb):
        i = nb + q
        dx = 0.0
        dy = 0.0
        dz = 0.0
        ss = 0.0
        c = 0
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        mi = mass[i]
        r0 = rest_density[i]
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            ex, ey, ez = minimum_image(ex, ey, ez, box)
            r2 = ex * ex + ey * ey + ez * ez
            r = math.sqrt(r2)
            g = grad_factor(kid, r, H)
            grad[0, k] = g * ex
            grad[1, k] = g * ey
            grad[2, k] = g * ez
            c += 1 if (r < H) & (r > 0.0) else 0
            wall = j < nb
            mj = mass[j]
            cij = mi if number else mj
            sd = r0 * volume[j] if wall else cij   # d rho_i / d x_i, pair by pair
            dx += sd * g * ex
            dy += sd * g * ey
            dz += sd * g * ez
            ss += 0.0 if wall else cij * cij * g * g * r2 / mj  # |d rho_i / d x_j|^2 / m_j
        rho = density[i]
        diag[q] = (dx * dx + dy * dy + dz * dz) / (rho * rho) + mi / (rho * rho) * ss
        count[q] = c
        scale[i] = mi / (rho * rho)


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def pressure_acceleration(model, nb, mass, rest_density, volume, scale, p, start, index,
                          grad, acc):
    """``acc_i = F_i / m_i`` of the module docstring's pressure force for the pressure
    ``p`` [Pa], every moving particle; walls 0."""
    n = mass.shape[0]
    number = model == NUMBER_DENSITY
    for i in prange(nb):
        acc[i, 0] = 0.0
        acc[i, 1] = 0.0
        acc[i, 2] = 0.0
    for q in prange(n - nb):
        i = nb + q
        fx = 0.0
        fy = 0.0
        fz = 0.0
        mi = mass[i]
        si = scale[i] * p[i]
        swall = si * rest_density[i]
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            wall = j < nb
            mj = mass[j]
            sj = scale[j] * p[j]
            cij = mi if number else mj
            cji = mj if number else mi
            s = swall * volume[j] if wall else cij * si + cji * sj
            fx += s * grad[0, k]
            fy += s * grad[1, k]
            fz += s * grad[2, k]
        acc[i, 0] = -fx / mi
        acc[i, 1] = -fy / mi
        acc[i, 2] = -fz / mi


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def density_rate(model, nb, mass, rest_density, volume, u, start, index, grad, rate):
    """``R_i(u)`` of the module docstring [kg/m^3/s] for every moving particle, for the
    velocity field ``u`` (walls at rest)."""
    n = mass.shape[0]
    number = model == NUMBER_DENSITY
    for q in prange(n - nb):
        i = nb + q
        s = 0.0
        ux = u[i, 0]
        uy = u[i, 1]
        uz = u[i, 2]
        mi = mass[i]
        r0 = rest_density[i]
        for k in range(start[q], start[q + 1]):
            j = np.uint32(index[k])  # unsigned: see kernels.py
            wall = j < nb
            c = r0 * volume[j] if wall else (mi if number else mass[j])
            wx = 0.0 if wall else u[j, 0]
            wy = 0.0 if wall else u[j, 1]
            wz = 0.0 if wall else u[j, 2]
            s += c * ((ux - wx) * grad[0, k] + (uy - wy) * grad[1, k]
                      + (uz - wz) * grad[2, k])
        rate[q] = s


@njit(cache=True, parallel=True)
def jacobi_update(nb, dt, base, rate, target, diag, count, surrounded, signed, p, dp, err,
                  rest_density, omega):
    """One sweep from the current velocities' density rate ``rate``: ``rho* = base + dt
    rate``; ``dp_i = omega (rho*_i - target_i) / (dt^2 K_i)`` and ``p_i += dp_i``, where
    ``p_i`` is clamped at 0 unless ``signed`` and i is surrounded (``dp_i`` is then the
    change that clamp leaves). ``err_i`` is i's share of the mean error of ``rho*``
    (module docstring), the residual before this sweep."""
    m = base.shape[0]
    dt2 = dt * dt
    for q in prange(m):
        i = nb + q
        r0 = rest_density[i]
        free = not (signed and count[q] >= surrounded)
        res = base[q] + dt * rate[q] - target[q]  # rho* - target [kg/m^3]
        k = diag[q] * dt2
        old = p[i]
        pi = old + omega * res / k if k > 0.0 else 0.0  # 0: no neighbours to push against
        if free and pi < 0.0:
            pi = 0.0
        p[i] = pi
        dp[i] = pi - old
        if free:
            err[q] = res / r0 if res > 0.0 else 0.0
        else:
            err[q] = abs(res) / r0


class DfsphSolves:
    """The work arrays and the sweeps both solves share; the pair gradients, the
    diagonal and the neighbour counts are made once per step, by the divergence solve."""

    def __init__(self, model: int, max_iterations: int, full_count: int):
        self.model = model
        self.max_iterations = int(max_iterations)
        self.surrounded = math.ceil(SURROUNDED * full_count)
        self.buf = Buffers(acc=(3,), total=(3,), scale=(), dp=())  # walls first
        self.work = Buffers(diag=(), count=(), base=(), rate=(), target=(), err=())
        self.grad = np.zeros((3, 0), dtype=GRAD_DTYPE)
        self.step = -1  # the step whose positions ``grad``, ``diag`` and ``count`` are of

    def moving_work(self, s):
        """The per-moving-particle work arrays (index ``i - n_boundary``)."""
        w = self.work.views(s)
        m = s.n - s.n_boundary
        return type(w)(*(a[:m] for a in w))

    def prepare(self, ctx, w, b):
        """Pair gradients, diagonal, counts and S of this step's positions."""
        if self.step == ctx.steps:
            return
        s = ctx.state
        nnz = int(ctx.start[-1])
        if self.grad.shape[1] < nnz:
            self.grad = np.zeros((3, int(1.25 * nnz) + 1), dtype=GRAD_DTYPE)
        pair_gradients(self.model, ctx.kernels.gradient, ctx.H, s.n_boundary, s.x, s.mass,
                       s.rest_density, s.density, s.volume, ctx.start, ctx.index, ctx.box,
                       self.grad, w.diag, w.count, b.scale)
        self.step = ctx.steps

    def drop_warm_start(self, p, w):
        """Start the particles that are not surrounded from zero: a value left from a
        step where such a particle was pressed against another body would throw it off
        once it is on its own (measured: a splashed water particle of duck_stream kept an
        impulse of 4e7 Pa s and left at 25 m/s)."""
        nb = p.shape[0] - w.count.shape[0]
        p[nb:][w.count < self.surrounded] = 0.0

    def rate(self, ctx, u, out):
        s = ctx.state
        density_rate(self.model, s.n_boundary, s.mass, s.rest_density, s.volume, u,
                     ctx.start, ctx.index, self.grad, out)

    def acceleration(self, ctx, p, b):
        """``b.acc`` = the acceleration of the pressure ``p`` (walls 0)."""
        s = ctx.state
        pressure_acceleration(self.model, s.n_boundary, s.mass, s.rest_density, s.volume,
                              b.scale, p, ctx.start, ctx.index, self.grad, b.acc)

    def sweep(self, ctx, p, u, dt, signed, tolerance, least, w, b):
        """Jacobi sweeps on ``p``, applied to the velocities ``u`` (``u += dt a(dp)``) as
        Bender & Koschier apply theirs, until the mean error of the density predicted
        from ``u`` is at most ``tolerance`` after at least ``least`` sweeps; returns
        (sweeps, mean error), sweeps negated where the cap was reached first. ``w.base`` holds the density (or 0, for the
        divergence, whose base is the change over one step) and ``w.target`` what the
        prediction ``base + dt R(u)`` must reach; ``b.total`` sums the acceleration of
        the sweeps' changes."""
        s = ctx.state
        nb = s.n_boundary
        m = s.n - nb
        err = 0.0
        for it in range(self.max_iterations + 1):
            self.rate(ctx, u, w.rate)
            jacobi_update(nb, dt, w.base, w.rate, w.target, w.diag, w.count,
                          self.surrounded, signed, p, b.dp, w.err, s.rest_density, OMEGA)
            err = float(w.err.sum()) / m if m else 0.0
            if err <= tolerance and it >= least:
                p[nb:] -= b.dp[nb:]  # converged before this sweep: it is not applied
                return max(it, 1), err
            if it == self.max_iterations:
                p[nb:] -= b.dp[nb:]
                break
            self.acceleration(ctx, b.dp, b)
            u[nb:] += dt * b.acc[nb:]
            b.total[nb:] += b.acc[nb:]
        return -self.max_iterations, err

    def apply(self, ctx, p, u, dt, b):
        """``u += dt a(p)`` (the warm start), and ``b.total = a(p)``."""
        nb = ctx.state.n_boundary
        self.acceleration(ctx, p, b)
        u[nb:] += dt * b.acc[nb:]
        b.total[:] = b.acc


class _Solve(Pass):
    """What both solves keep: their sweeps per step since the last frame."""

    kind = ""

    def __init__(self, solves: DfsphSolves, tolerance: float):
        self.solves = solves
        self.tolerance = float(tolerance)
        self.iterations = []   # sweeps of each step since the last frame
        self.errors = []       # the mean error each of those solves ended at

    def frame_record(self):
        its, errs = self.iterations, self.errors
        rec = {f"{self.name}_iterations_mean": float(np.mean(its)) if its else 0.0,
               f"{self.name}_iterations_max": int(max(its)) if its else 0,
               f"{self.name}_error_max": float(max(errs)) if errs else 0.0}
        self.iterations, self.errors = [], []
        return rec

    def begin(self, ctx):
        """(the shared solves, their moving-particle work arrays, their all-particle
        buffers), the pair gradients, diagonal and counts made for this step."""
        sv = self.solves
        w = sv.moving_work(ctx.state)
        b = sv.buf.views(ctx.state)
        sv.prepare(ctx, w, b)
        return sv, w, b

    def unstable(self, ctx, it, err, w):
        return Unstable(f"DFSPH {self.kind} solve did not converge at step {ctx.steps + 1}: "
                        f"mean error {100 * err:.3g}% after {-it} iterations "
                        f"(physics.pressure.max_iterations) at a step of {ctx.dt:.3e} s "
                        f"(simulation.time_step.min {ctx.rule.min:.3e} s); tolerance "
                        f"{100 * self.tolerance:.3g}%", self.name, np.argsort(-w.err)[:10])


class DivergenceSolve(_Solve):
    """The divergence-free solve: corrects the velocities so that the density's rate of
    change vanishes (module docstring). It also measures the compression the last step
    left, ``density_error_mean_max`` of the frame's record (the largest over its steps of
    the mean ``max(rho_i / rho0_i - 1, 0)`` of the summed density)."""

    name = "divergence_solve"
    kind = "divergence-free"

    def __init__(self, solves, tolerance):
        super().__init__(solves, tolerance)
        self.compression = []
        self.capped = 0  # steps whose solve reached the cap, since the last frame

    def frame_record(self):
        rec = super().frame_record()
        rec["density_error_mean_max"] = max(self.compression) if self.compression else 0.0
        rec["divergence_solve_capped"] = self.capped
        self.compression = []
        self.capped = 0
        return rec

    def run(self, ctx):
        s = ctx.state
        nb = s.n_boundary
        if s.n == nb:
            return
        sv, w, b = self.begin(ctx)
        over = s.density[nb:] / s.rest_density[nb:] - 1.0
        self.compression.append(float(np.maximum(over, 0.0).mean()))
        # the last step's dt (the first step: the cap); the impulse enters the sweeps as
        # the pressure Q / dt, whose velocity change over dt is the impulse's, and base is
        # the density change of one step, dt R(v)
        dt = ctx.dt if ctx.dt > 0.0 else ctx.rule.max
        w.base[:] = 0.0
        w.target[:] = 0.0
        q = s.impulse
        q[nb:] /= dt
        sv.drop_warm_start(q, w)
        sv.apply(ctx, q, s.v, dt, b)
        it, err = sv.sweep(ctx, q, s.v, dt, True, self.tolerance, MIN_SWEEPS_DIVERGENCE, w,
                           b)
        if it < 0:  # kept, and the run goes on (module docstring)
            self.capped += 1
        self.iterations.append(abs(it))
        self.errors.append(err)
        q[nb:] *= dt


class DensitySolve(_Solve):
    """The constant-density solve: the pressure whose force brings every particle's
    predicted density to its rest density (module docstring); adds that force, and
    halves the step where the sweeps cannot converge within the cap."""

    name = "density_solve"
    kind = "constant-density"

    def __init__(self, solves, tolerance, d: float):
        super().__init__(solves, tolerance)
        self.d = float(d)
        self.cap = math.inf   # the step limit the last solve sets (see run)
        self.halvings = 0     # halvings since the last frame

    def run(self, ctx):
        s = ctx.state
        nb = s.n_boundary
        if s.n == nb:
            return
        sv, w, b = self.begin(ctx)
        other = s.force[nb:] / s.mass[nb:, None]  # every other force's acceleration
        sv.drop_warm_start(s.pressure, w)
        w.base[:] = s.density[nb:]
        w.target[:] = s.rest_density[nb:]
        dt = ctx.dt
        halved = 0
        while True:
            vstar = s.v.copy()
            vstar[nb:] += dt * other
            sv.apply(ctx, s.pressure, vstar, dt, b)
            it, err = sv.sweep(ctx, s.pressure, vstar, dt, False, self.tolerance,
                               MIN_SWEEPS, w, b)
            if it > 0:
                break
            if 0.5 * dt < ctx.rule.min:
                ctx.dt = dt
                raise self.unstable(ctx, it, err, w)
            dt *= 0.5
            halved += 1
        if halved:
            ctx.dt = dt
            ctx.dt_limit = "pressure_solve"
        if dt > 0.0:
            easy = halved == 0 and it <= sv.max_iterations // 4
            self.cap = 2.0 * dt if easy else dt
        self.halvings += halved
        self.iterations.append(it)
        self.errors.append(err)
        s.force[nb:] += s.mass[nb:, None] * b.total[nb:]

    def dt_limits(self, ctx, v_max, a_max):
        limits = [("pressure_solve", self.cap)] if math.isfinite(self.cap) else []
        if v_max > 0.0:
            limits.append(("flow_cfl", ctx.rule.flow_cfl * self.d / v_max))
        return tuple(limits)

    def frame_record(self):
        rec = super().frame_record()
        rec["density_solve_halvings"] = self.halvings
        self.halvings = 0
        return rec


def build(scene, asm, earlier):
    """The two solves of ``physics.pressure.model = "dfsph"``, sharing their work arrays."""
    pr = scene.physics.pressure
    solves = DfsphSolves(DENSITY_MODELS[scene.simulation.density_model], pr.max_iterations,
                         lattice_neighbours(asm.H, asm.d))
    return [DivergenceSolve(solves, pr.divergence_tolerance),
            DensitySolve(solves, pr.density_tolerance, asm.d)]


EFFECT = Effect(
    "pressure_dfsph", passes={"divergence_solve": "forces", "density_solve": "integrate"},
    table="physics.pressure", when=lambda scene, asm: scene.physics.pressure.model == "dfsph",
    build=build, requires=("density",),
    reads=("x", "v", "mass", "volume", "density", "rest_density", "pressure", "impulse",
           "force"),
    writes=("v", "pressure", "impulse", "force"),
    context_reads=("start", "index", "dt", "steps"), context_writes=("dt", "dt_limit"),
    doc="DFSPH: divergence-free and constant-density pressure solves (Bender & Koschier)")
