"""The clock: frame schedule, the step loop, timers, health checks and the run record.

``OUT/run.json`` is rewritten (atomically) after every frame, so a run that stops for any
reason leaves a record of what it did: versions, thread count, steps, time-step
statistics, seconds per pass and per-frame health:

* ``max_speed`` [m/s];
* ``density_error_mean`` / ``density_error_max``: compression ``max(rho/rho0 - 1, 0)`` over
  the moving particles, mean and max (free-surface particles, whose kernel support is
  truncated, read below rho0 and count as 0);
* ``nan_count``: particles with a non-finite position or velocity (a run stops at the
  first one, so a written frame always has 0);
* ``clamped``: particles the wall safety net put back since the previous frame;
  ``clamped_open``: those of them put back at a face that is not a wall (solid particles
  at the sides or top of a ``floor`` container, any face of a ``none`` one);
* ``outflow``: fluid particles that left through a face that is not a wall (the sides
  and top of a ``floor`` container, any face of a ``none`` one) since the previous frame,
  removed from the simulation (the record's ``outflow`` is their total);
* ``out_of_container``: particles outside the container box (0 by construction).
"""
from __future__ import annotations

import functools
import math
import platform
import shutil
import time
from pathlib import Path

import numpy as np

from . import __version__
from . import checkpoint
from .errors import OutputError
from .io import interrupt, layout
from .io.files import atomic_write_json, atomic_write_text
from .io.frames import FrameWriter, write_dump
from .neighbors import CellList, PeriodicCellList
from .physics.effect import CONTEXT_FIELDS, FIELD_STAGES, StepContext
from .physics.integrator import Integrate
from .state import Kind
from .step import Unstable, build_passes


def iteration_note(rec: dict) -> str:
    """The progress line's note on a frame's implicit solves: the mean sweeps per step of
    each (``<solve>_iterations_mean`` in the frame's record), or nothing."""
    its = [(k[:-len("_iterations_mean")].replace("_", " "), v) for k, v in rec.items()
           if k.endswith("_iterations_mean")]
    return ", ".join(f"{name} {v:.1f} it/step" for name, v in its)


def frame_times(end_time: float, fps: float) -> list[float]:
    n = int(math.floor(end_time * fps + 1e-9))
    times = [k / fps for k in range(n + 1)]
    if end_time - times[-1] > 1e-9 * max(1.0, end_time):
        times.append(end_time)
    return times


def modules_to_compile(passes) -> list[str]:
    """The modules of ``passes`` whose Numba kernels have no entry at all in Numba's cache
    (their ``__pycache__``, or ``NUMBA_CACHE_DIR``): they compile at their first call,
    which on a machine's first run takes tens of seconds before the first frame. (A
    module whose kernels are cached for other variants than the scene's compiles those
    few alone, in seconds, and is not listed.)"""
    import sys

    from numba.core.registry import CPUDispatcher

    modules = {type(p).__module__ for p in passes}
    if any(p.stage == "neighbors" for p in passes):
        modules.add("sphsolid.neighbors.cell_list")
    cold = []
    for name in sorted(modules):
        indexes = [getattr(getattr(getattr(obj, "_cache", None), "_cache_file", None),
                           "_index_path", None)
                   for obj in vars(sys.modules[name]).values()
                   if isinstance(obj, CPUDispatcher) and obj.__module__ == name]
        indexes = [Path(i) for i in indexes if i is not None]
        if indexes and not any(i.exists() for i in indexes):
            cold.append(name)
    return cold


@functools.cache
def _compile_patch_kernels() -> None:
    """Compile (or load from Numba's cache) the kernels of a patched neighbour build now,
    during set-up, instead of at the first patch in the middle of the run's steps: a patch
    on 64 points, one of which moved past skin / 2. Once per process."""
    cl = CellList(np.zeros(3), np.ones(3), 0.25, skin=0.05, patch_fraction=0.5)
    x = np.random.default_rng(0).uniform(0.0, 1.0, size=(64, 3))
    cl.build(x, 8)
    x[9] += 0.04
    cl.build(x, 8)


class _FromContext:
    """A :class:`Simulation` attribute that is the step context's field of that name."""

    def __init__(self, name: str):
        self.name = name

    def __get__(self, sim, owner=None):
        return self if sim is None else getattr(sim.ctx, self.name)

    def __set__(self, sim, value):
        setattr(sim.ctx, self.name, value)


class Simulation:
    """The passes of a scene and the clock that steps them.

    The passes read and write ``ctx`` (:class:`StepContext`); every field of it is also an
    attribute of the simulation (``sim.t``, ``sim.dt``, ``sim.start``, ...), so a pass can
    be run on either."""

    def __init__(self, scene, asm, fuse: bool = True):
        self.scene = scene
        self.asm = asm
        if asm.periodic:
            # images across the periodic faces; no skin (neighbors/periodic.py)
            cells = PeriodicCellList(asm.grid_lo, asm.grid_hi, asm.H, asm.box_lo, asm.box_hi,
                                     asm.periodic)
        else:
            cells = CellList(asm.grid_lo, asm.grid_hi, asm.H,
                             skin=scene.simulation.neighbor_skin * asm.H,
                             patch_fraction=scene.simulation.neighbor_patch)
        self.ctx = StepContext(
            state=asm.state, kernels=asm.kernels, H=asm.H, h=asm.h,
            rule=scene.simulation.time_step, cells=cells, box=asm.box)
        self.box_lo = asm.box_lo
        self.box_hi = asm.box_hi
        self.walled = asm.walled
        # fuse=False: each effect in passes of its own (the registry's fusions undone), so
        # a study can time or weigh each effect's force apart; the same physics
        self.passes = build_passes(scene, asm) if fuse else build_passes(scene, asm, fusions=())
        if (self.cells.skin > 0.0 and self.cells.patch_fraction > 0.0
                and any(p.stage == "neighbors" for p in self.passes)):
            _compile_patch_kernels()
        self.timers = {p.name: 0.0 for p in self.passes}
        # a pass's first call in this process compiles its kernels, or loads them from
        # Numba's cache: timed apart, so that ``timers`` is the cost of the steps alone
        self.first_call_timers = {p.name: 0.0 for p in self.passes}
        self._called = set()
        self.cell_order_seconds = 0.0  # not a pass: once per frame, in advance_to
        self.dt_stats = {"min": math.inf, "max": 0.0, "sum": 0.0, "limits": {}}

    @property
    def pass_names(self):
        return [p.name for p in self.passes]

    @property
    def clamped(self):
        """Per moving particle, 1 where the wall safety net moved it in the last step."""
        return next(p.clamped for p in self.passes if isinstance(p, Integrate))

    def refresh_fields(self) -> None:
        """Neighbours, density and pressure of the current positions (for frame 0)."""
        for p in self.passes:
            if p.stage in FIELD_STAGES:
                t0 = time.perf_counter()
                p.run(self.ctx)
                if p.name not in self._called:
                    self._called.add(p.name)
                    self.first_call_timers[p.name] += time.perf_counter() - t0

    def step(self) -> None:
        timers = self.timers
        ctx = self.ctx
        for p in self.passes:
            t0 = time.perf_counter()
            p.run(ctx)
            if p.name in self._called:
                timers[p.name] += time.perf_counter() - t0
            else:
                self._called.add(p.name)
                self.first_call_timers[p.name] += time.perf_counter() - t0
        if self.asm.periodic:
            self.wrap_periodic()
        if ctx.leaving is not None and len(ctx.leaving):
            self.remove_outflow(ctx.leaving)
        if ctx.dt_limit == "frame":
            ctx.t = ctx.t_next_frame  # land exactly on the frame time
        else:
            ctx.t += ctx.dt
        ctx.steps += 1
        st = self.dt_stats
        st["min"] = min(st["min"], ctx.dt)
        st["max"] = max(st["max"], ctx.dt)
        st["sum"] += ctx.dt
        st["limits"][ctx.dt_limit] = st["limits"].get(ctx.dt_limit, 0) + 1

    def advance_to(self, t_end: float) -> None:
        # a fresh neighbour superset at every frame start, where a resumed run starts too:
        # the lists' order (round-off in the sums) is then the same whether or not the run
        # was stopped and resumed (neighbors/cell_list.py)
        self.cells.invalidate()
        if self.scene.simulation.cell_order:
            t0 = time.perf_counter()
            self.cell_order()
            self.cell_order_seconds += time.perf_counter() - t0
        self.t_next_frame = t_end
        while self.t < t_end:
            self.step()

    def cell_order(self) -> None:
        """Renumber the fluid particles by the cell they are in, among the fluid slots.

        Emitted water is stored in the order it left the nozzle, and splashing water mixes,
        so after a while a particle's neighbours sit anywhere in memory and every pair loop
        waits on the cache: without the renumbering a step takes longer on both duck
        scenes (``paper_table.py --ab`` measures it; the figures are in
        docs/performance.md). Solids keep their slots (their
        rest configuration and held particles are indices) and walls never move. The
        permutation is a function of the positions alone (a stable sort by cell), made
        where the run could be resumed, so it is the same for any thread count and in a
        resumed run; sums over neighbours change order, so results change at round-off
        level only (tests/unit/test_cell_order.py)."""
        s = self.state
        nb = s.n_boundary
        slots = nb + np.flatnonzero(s.kind[nb:] == Kind.FLUID)
        if len(slots) < 2:
            return
        perm = np.argsort(self.cells.cell_keys(s.x[slots]), kind="stable")
        if np.all(perm[1:] > perm[:-1]):
            return  # already in cell order
        s.permute(slots, slots[perm])

    def wrap_periodic(self) -> None:
        """Bring the moving particles that a pass after the integration (a shift) moved
        across a periodic face back in through the opposite one: the integrator wraps its
        own moves, and every position is in the domain at the end of a step."""
        s = self.state
        x = s.x[s.moving]
        lo, hi = self.box_lo, self.box_hi
        for a in self.asm.periodic:
            L = hi[a] - lo[a]
            out = (x[:, a] < lo[a]) | (x[:, a] >= hi[a])
            if out.any():
                x[out, a] = lo[a] + np.mod(x[out, a] - lo[a], L)

    def remove_outflow(self, slots) -> None:
        """Remove the fluid particles at storage ``slots``, which left the domain through
        a face that is not a wall, and count them as outflow. Solid and wall slots stay
        (``ParticleState.remove_fluid``); the neighbour lists are rebuilt from scratch at
        the next step (a function of the positions alone, so a resumed run and any thread
        count rebuild the same ones), and every pass's per-particle arrays follow ``n``."""
        self.state.remove_fluid(slots)
        self.outflow_count += len(slots)
        self.ctx.leaving = None
        self.cells.invalidate()

    # -- health -------------------------------------------------------------------------
    def frame_health(self) -> dict:
        s = self.state
        sl = s.moving
        v = s.v[sl]
        speed = np.sqrt(np.einsum("ij,ij->i", v, v)) if len(v) else np.zeros(0)
        rho0 = s.rest_density[sl]
        err = np.maximum(s.density[sl] / rho0 - 1.0, 0.0) if len(v) else np.zeros(0)
        x = s.x[sl]
        bad = ~np.all(np.isfinite(x) & np.isfinite(v), axis=1)
        outside = np.any((x < self.box_lo - 1e-12) | (x > self.box_hi + 1e-12), axis=1)
        rec = {
            "time": self.t,
            "step": self.steps,
            "max_speed": float(speed.max()) if len(speed) else 0.0,
            "density_error_mean": float(err.mean()) if len(err) else 0.0,
            "density_error_max": float(err.max()) if len(err) else 0.0,
            "nan_count": int(bad.sum()),
            "clamped": self.clamp_count,
            "clamped_open": self.open_clamp_count,
            "outflow": self.outflow_count,
            "out_of_container": int(outside.sum()),
        }
        self.clamp_count = 0
        self.open_clamp_count = 0
        self.outflow_count = 0
        for p in self.passes:
            rec.update(p.frame_record())
        return rec


for _name in CONTEXT_FIELDS:
    setattr(Simulation, _name, _FromContext(_name))


def versions() -> dict:
    import numba

    return {"sphsolid": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__,
            "platform": platform.platform()}


def mesh_file_digests(scene) -> dict:
    """``{body name: {"file": path, "sha256": hex}}`` for every mesh body of the scene."""
    from .geometry.mesh import file_sha256

    return {b.name: {"file": str(b.file), "sha256": file_sha256(b.file)}
            for b in scene.bodies if b.shape == "mesh"}


def prepare_out(out: Path, overwrite: bool, scene_path=None) -> None:
    """Make OUT ready for a fresh run. A run there is replaced only with ``--overwrite``,
    its meshes and pictures with it (they show the run replaced). A folder that is not a
    run but holds a file of a run's name (a scene.toml of the user's, say) is left alone
    unless ``--overwrite``; the scene being run is never overwritten."""
    is_run = layout.is_run(out)
    # a run's own scene.toml may be run again in its folder (it is its resolved copy); a
    # scene.toml of the user's in a folder that is not a run is never replaced
    if not is_run and scene_path is not None and (out / layout.SCENE).exists() and \
            (out / layout.SCENE).resolve() == Path(scene_path).resolve():
        raise OutputError(f"--out {out} would overwrite the scene being run ({scene_path}) "
                          f"with its resolved copy; choose another --out")
    # meshes/ and render/ only where OUT is a run: a folder of the user's may hold a
    # meshes/ of its own, as scenes/ does
    clash = [name for name in layout.RUN_FILES + (layout.DERIVED if is_run else ())
             if (out / name).exists()]
    if not clash:
        return
    if not overwrite:
        if is_run:
            raise OutputError(f"{out} already holds a run; pass --resume to continue it, "
                              f"--overwrite to replace it or choose another --out")
        raise OutputError(f"{out} is not a run folder but holds {', '.join(clash)}, which "
                          f"a run would replace; choose another --out, or pass "
                          f"--overwrite to replace them")
    for name in clash:
        p = out / name
        if name in layout.DERIVED:
            from .surface.commands import remove_mesh_and_render_files

            remove_mesh_and_render_files(p)
        elif p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink()



class Run:
    """A simulation writing frames, ``run.json`` and ``checkpoint.npz`` into ``out``.

    ``resume``: a checkpoint (``checkpoint.read``) of this scene in ``out``; it is checked
    and restored before anything is written, and the run goes on after its frame."""

    def __init__(self, sim: Simulation, out, scene_text: str, progress=None, resume=None,
                 on_frame=None):
        self.sim = sim
        self.on_frame = on_frame  # on_frame(k, sim) after frame k is written (api.run)
        self.out = Path(out)
        self.progress = progress
        self.frames: list[dict] = []
        self.status = "running"
        self.failure = None
        self.fingerprint = checkpoint.fingerprint(sim.scene, sim.asm)  # the t = 0 state
        # what each mesh body was sampled from, so that `sphsolid mesh` can tell an
        # edited mesh file from the run's
        self.mesh_files = mesh_file_digests(sim.scene)
        self.first = 0          # first frame this run writes
        self.resumes: list[dict] = []
        self.wall_before = 0.0  # wall seconds of the runs before a resume
        pvd = []
        if resume is not None:
            pvd = self._restore(resume)
        self.wall_start = time.perf_counter()
        self.out.mkdir(parents=True, exist_ok=True)
        self.writer = FrameWriter(self.out) if sim.scene.output.particles else None
        if self.writer is not None:
            self.writer.times = pvd
        atomic_write_text(self.out / layout.SCENE, scene_text)

    def _restore(self, ck) -> list:
        sim = self.sim
        times = frame_times(sim.scene.simulation.end_time, sim.scene.simulation.fps)
        k = checkpoint.restore(sim, ck, self.fingerprint, times, self.out / checkpoint.NAME)
        meta = ck["meta"]
        self.first = k + 1
        self.frames = meta["frames"][:k + 1]
        self.wall_before = float(meta["wall_seconds"])
        self.resumes = meta["resumes"] + [{"frame": k, "time": sim.t, "steps": sim.steps}]
        # a frame written after the checkpoint (or a dump) belongs to the part run again
        for f in (self.out / layout.PARTICLES).glob(layout.FRAME_GLOB):
            m = layout.FRAME_RE.match(f.name)
            if m and int(m.group(1)) > k:
                f.unlink()
        (self.out / layout.FAILURE_DUMP).unlink(missing_ok=True)
        # the temporary file of a write the stopped run did not finish (io/files.py)
        for folder in (self.out, self.out / layout.PARTICLES):
            for f in folder.glob(".*"):
                if layout.RUN_TEMPORARY.match(f.name) and f.is_file():
                    f.unlink()
        return [(int(j), float.fromhex(th)) for j, th in meta["pvd_times"] if int(j) <= k]

    def record(self) -> dict:
        import numba

        sim = self.sim
        st = sim.dt_stats
        steps = max(sim.steps, 1)
        wall = time.perf_counter() - self.wall_start
        n_moving = sim.state.n - sim.state.n_boundary
        return {
            "status": self.status,
            "failure": self.failure,
            "versions": versions(),
            "threads": numba.get_num_threads(),
            "particles": {"moving": n_moving, "walls": sim.state.n_boundary,
                          "bodies": {b.name: b.count for b in sim.asm.bodies}},
            # fluid particles removed after leaving through a face that is not a wall
            "outflow": sum(f.get("outflow", 0) for f in self.frames),
            "passes": sim.pass_names,
            "seconds_per_pass": {k: round(v, 6) for k, v in sim.timers.items()},
            # each pass's first call in each process: Numba compiling its kernels or
            # loading them from its cache, and one call's work
            "seconds_first_call_per_pass": {k: round(v, 6)
                                            for k, v in sim.first_call_timers.items()},
            "seconds_cell_order": round(sim.cell_order_seconds, 6),
            "steps": sim.steps,
            "simulated_time": sim.t,
            "wall_seconds": self.wall_before + wall,
            "resumed": self.resumes,
            "time_step": {"min": st["min"] if sim.steps else None, "max": st["max"],
                          "mean": st["sum"] / steps, "limited_by": st["limits"]},
            "speed_of_sound": sim.asm.c,
            "mesh_files": self.mesh_files,
            "frames": self.frames,
        }

    def save_record(self) -> None:
        atomic_write_json(self.out / layout.RUN_RECORD, self.record())

    def _frame(self, k: int) -> None:
        rec = self.sim.frame_health()
        rec["frame"] = k
        if self.writer is not None:
            extra = {}
            for p in self.sim.passes:
                extra.update(p.frame_fields(self.sim))
            self.writer.write(k, self.sim.t, self.sim.state, extra)
        # listed once its file is there, so that a stop while the file is written does
        # not count it in run.json and the exit message
        self.frames.append(rec)
        self.save_record()
        checkpoint.write(self.out / checkpoint.NAME, self.sim, k, self.frames,
                         self.writer.times if self.writer is not None else [],
                         self.fingerprint,
                         self.wall_before + time.perf_counter() - self.wall_start,
                         self.resumes)
        if self.on_frame is not None:
            self.on_frame(k, self.sim)

    def execute(self) -> None:
        sim = self.sim
        times = frame_times(sim.scene.simulation.end_time, sim.scene.simulation.fps)
        n = len(times) - 1
        try:
            if self.first == 0:
                sim.refresh_fields()
                if self.writer is not None:
                    self.writer.write_walls(sim.state)
                self._frame(0)
            elif self.writer is not None and not (self.out / layout.WALLS).exists():
                self.writer.write_walls(sim.state)
            if self.progress:
                self.progress.start(sim.t, sim.steps)
            for k in range(max(self.first, 1), n + 1):
                sim.advance_to(times[k])
                self._frame(k)
                if self.progress:
                    self.progress.update(k, sim.t, sim.dt, sim.steps, final=(k == n),
                                         note=iteration_note(self.frames[-1]))
                interrupt.check()  # a stop a library swallowed (io/interrupt.py)
        except Unstable as exc:
            self.status = "unstable"
            ids = exc.ids[:1000]
            dump = self.out / layout.FAILURE_DUMP
            # the ids the frames list (storage indices change with the cell order)
            pids = sim.state.id[sim.state.n_boundary + ids]
            self.failure = {"time": sim.t, "step": sim.steps + 1, "quantity": exc.quantity,
                            "message": str(exc), "particle_ids": pids.tolist(),
                            "dump": dump.name}
            with interrupt.deferred():
                if len(ids):
                    write_dump(dump, sim.state, ids, str(exc))
                self.save_record()
            raise
        except KeyboardInterrupt:
            self.status = "interrupted"
            with interrupt.deferred():  # a second Ctrl-C must not leave status "running"
                self.save_record()
            raise
        self.status = "completed"
        self.save_record()

    def summary(self) -> str:
        sim = self.sim
        rec = self.record()
        total = sum(sim.timers.values()) or 1.0
        first = sum(sim.first_call_timers.values())
        lines = [f"{sim.steps} steps, {rec['simulated_time']:.4g} s simulated in "
                 f"{rec['wall_seconds']:.1f} s wall, {first:.1f} s of it the passes' "
                 f"first calls (compiling, or loading Numba's cache); the passes' other "
                 f"calls:"]
        for name, sec in sim.timers.items():
            lines.append(f"  {name:<22s} {sec:9.3f} s  {100 * sec / total:5.1f}%")
        return "\n".join(lines)

