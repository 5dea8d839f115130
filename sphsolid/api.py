"""sphsolid from Python: load a scene, run it with a call per frame, read a run's frames.

    from sphsolid import api

    scene = api.load_scene("scenes/dam_break.toml", set=["simulation.end_time=0.2"])
    api.run("scenes/dam_break.toml", out="out/dam", set=["simulation.end_time=0.2"],
            on_frame=lambda f: print(f.index, f.time, f.x[:, 0].max()))
    for f in api.read_frames("out/dam"):
        print(f.time, f.v[f.kind == 0].mean(axis=0))

For a study that steps a scene itself (the benchmarks do), ``simulation`` builds the
stepping object without writing anything:

    sim = api.simulation("scenes/dam_break.toml", set=["simulation.particle_spacing=0.02"])
    sim.advance_to(0.1)                  # step to t = 0.1 s
    sim.state.x[sim.state.moving]        # positions of the moving particles [m]

``run`` writes what ``sphsolid run`` writes (frames, ``run.json``, the checkpoint) and
raises what the command reports as an error: a :class:`~sphsolid.errors.CommandError`
subclass whose ``code`` is the command's exit code (a bad scene: ``SceneError``; an OUT
that holds another run: ``OutputError``; a run that goes unstable: ``RunUnstable``, its
finished frames kept). Units are SI: m, s, kg/m^3, Pa, m/s.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Optional

import numpy as np

from .errors import OutputError, RunUnstable
from .io import layout


@dataclass(frozen=True)
class Frame:
    """The moving particles of one frame, sorted by id. Ids are unique and stable: the
    same id is the same particle in every frame. Emitted particles appear with new ids;
    a fluid particle that left an open domain (outflow) is gone from the later frames, so
    match particles across frames by ``id``, not by row."""

    index: int               # frame number: 0 is the start
    time: float              # simulated time [s]
    x: np.ndarray            # (n, 3) positions [m]
    v: np.ndarray            # (n, 3) velocities [m/s]
    density: np.ndarray      # (n,) [kg/m^3]
    pressure: np.ndarray     # (n,) [Pa]
    kind: np.ndarray         # (n,) 0 fluid, 1 solid
    body: np.ndarray         # (n,) index of the body or emitter the particle came from
    id: np.ndarray           # (n,) particle id


def load_scene(path, set=()):
    """The scene of ``path`` (a TOML file) with ``set`` overrides (``"key=value"``, as
    ``--set``), checked; raises ``SceneError`` naming the file and key."""
    from .scene import load_scene as _load

    return _load(path, list(set))


def _scene_and_path(scene, set):
    """(the scene, the file it came from or "") of a path with ``set`` overrides, or of a
    scene already loaded (which takes no overrides)."""
    if isinstance(scene, (str, Path)):
        return load_scene(scene, set), scene
    if set:
        raise TypeError("set= applies to a scene path, not to a loaded scene")
    return scene, ""


def simulation(scene, set=(), *, checkpoint=None, fuse=True):
    """A :class:`~sphsolid.simulation.Simulation` of ``scene`` (a path, with ``set``
    overrides, or a scene from :func:`load_scene`), its bodies and walls sampled and its
    fields (neighbours, density, pressure) made for t = 0, ready to step. Nothing is
    written. ``checkpoint``: an OUT folder of a finished or stopped run of the same scene,
    whose last frame's state the simulation starts from (as ``run --resume`` does; only
    ``simulation.end_time`` and ``threads`` may differ); the next frame start is then
    pushed a simulated second away, so that ``step`` is a plain step. ``fuse=False``
    keeps every effect in passes of its own where the step would fuse two into one pair
    loop (pressure and artificial viscosity): the same physics, slower, with each force
    apart for a study to weigh.

    What a study reads and calls on it:

    - ``step()``, ``advance_to(t)``: one time step; steps until ``t`` [s], the last step
      landing on it;
    - ``t``, ``dt``, ``steps``: the simulated time [s], the last step [s], steps taken;
    - ``state``: the particles (``x``, ``v`` [m/s], ``density``, ``pressure``, ``kind``,
      ``body``, ``id``, ``mass``; walls first, ``state.moving`` selects the rest);
    - ``passes``, ``timers``, ``first_call_timers``: the step's passes in order, and
      each pass's wall seconds (the first call, which compiles, apart);
    - ``t_next_frame``: the next frame's time [s]; a step never passes it;
    - ``dt_stats``: the smallest, largest and summed step, and how often each limit set it.

    Raises ``SceneError`` for a bad scene and ``CheckpointError`` for a checkpoint of
    another scene."""
    from .assemble import assemble
    from .simulation import Simulation

    scene, path = _scene_and_path(scene, set)
    sim = Simulation(scene, assemble(scene, path), fuse=fuse)
    if checkpoint is None:
        sim.refresh_fields()
        return sim
    from . import checkpoint as ckpt
    from .simulation import frame_times

    folder = Path(checkpoint)
    ck = ckpt.read(folder / ckpt.NAME)
    t = float.fromhex(ck["meta"]["t_hex"])
    # the frame schedule through the checkpoint's frame (the run may have had another
    # end_time: the fingerprint leaves it out)
    times = frame_times(max(scene.simulation.end_time, t + 1.0), scene.simulation.fps)
    ckpt.restore(sim, ck, ckpt.fingerprint(scene, sim.asm), times, folder)
    sim.t_next_frame = sim.t + 1.0
    return sim


def frame_times(scene) -> list:
    """The frame times [s] of a loaded scene, frame 0 (t = 0) first: every 1/fps, and
    ``end_time`` last where it falls between two."""
    from .simulation import frame_times as _times

    return _times(scene.simulation.end_time, scene.simulation.fps)


def estimate(scene, set=(), *, threads=None):
    """What ``sphsolid validate --estimate`` prints, as an
    :class:`~sphsolid.estimate.Estimate`: the run's wall time [s] (``seconds``), its steps
    at the first time step, its moving particle-steps and the cost per particle-step [s]
    timed now on a calibration block at ``threads`` (default: the scene's
    ``simulation.threads``). ``scene``: a path, with ``set`` overrides, or a loaded
    scene. An estimate: the step shrinks where the flow speeds up."""
    from .assemble import assemble
    from .estimate import estimate as _estimate
    from .estimate import first_time_step
    from .step import build_passes

    scene, path = _scene_and_path(scene, set)
    asm = assemble(scene, path)
    dt, _, _ = first_time_step(scene, asm, build_passes(scene, asm))
    return _estimate(scene, asm, dt, threads if threads is not None else scene.simulation.threads)


def _frame_of(k: int, sim) -> Frame:
    s = sim.state
    sl = s.moving
    order = s.id_order()  # as the frame files have them
    take = lambda a: np.array(a[sl][order])  # noqa: E731 - a copy, in id order
    return Frame(index=k, time=float(sim.t), x=take(s.x), v=take(s.v),
                 density=take(s.density), pressure=take(s.pressure), kind=take(s.kind),
                 body=take(s.body), id=take(s.id))


def run(path, out=None, *, set=(), on_frame: Optional[Callable[[Frame], None]] = None,
        threads: Optional[int] = None, overwrite: bool = False) -> dict:
    """Run the scene ``path`` (with ``set`` overrides) into ``out`` (default: the scene's
    ``output.dir``), calling ``on_frame(frame)`` after each frame is written, frame 0
    included. ``threads``: Numba threads (default: the scene's ``simulation.threads``).
    Returns the run's record (``run.json``)."""
    import json

    from .assemble import assemble
    from .scene import dump_scene
    from .simulation import Run, Simulation, prepare_out
    from .step import Unstable
    from .surface.jobs import set_threads

    scene = load_scene(path, set)
    asm = assemble(scene, path)
    out = Path(out if out is not None else scene.output.dir)
    set_threads(threads if threads is not None else scene.simulation.threads)
    try:
        prepare_out(out, overwrite, path)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(exc)) from None
    sim = Simulation(scene, asm)
    hook = None if on_frame is None else (lambda k, s: on_frame(_frame_of(k, s)))
    runner = Run(sim, out, dump_scene(scene), on_frame=hook)
    try:
        runner.execute()
    except Unstable as exc:
        raise RunUnstable(f"{path}: unstable at t = {runner.failure['time']:.6g} s: {exc}; "
                          f"{len(runner.frames)} finished frames kept in {out}") from None
    return json.loads((out / layout.RUN_RECORD).read_text(encoding="utf-8"))


def read_frames(out) -> Iterator[Frame]:
    """The frames of the run in ``out``, in order, as numpy arrays (float64 positions and
    fields, as written: float32 precision)."""
    from .io.frames import read_vtu

    out = Path(out)
    pvd = out / layout.PVD
    if not pvd.is_file():
        raise OutputError(f"{out} holds no run's frames: {pvd} is missing")
    for ds in ET.parse(pvd).getroot().iter("DataSet"):
        f = out / ds.get("file")
        k = int(layout.FRAME_RE.match(f.name).group(1))
        points, pd = read_vtu(f)
        yield Frame(index=k, time=float(ds.get("timestep")),
                    x=np.asarray(points, dtype=np.float64).reshape(-1, 3),
                    v=np.asarray(pd["velocity"], dtype=np.float64),
                    density=np.asarray(pd["density"], dtype=np.float64),
                    pressure=np.asarray(pd["pressure"], dtype=np.float64),
                    kind=np.asarray(pd["kind"]).astype(np.int64),
                    body=np.asarray(pd["body"]).astype(np.int64),
                    id=np.asarray(pd["id"]).astype(np.int64))
