"""``sphsolid mesh OUT`` and ``sphsolid render OUT``: the work behind the parsers of
``sphsolid/cli.py``.

Each command picks the frames, runs them in parallel (:mod:`.jobs`) and reports; an
expected failure is a :class:`~sphsolid.errors.CommandError`, which ``cli.main`` turns
into one line on stderr and its exit code.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import ExitCode, Interrupted, OutputError, ToolError, UsageError
from ..io import layout
from .jobs import FrameProgress, cores, run_frames
from .meshing import RunOutput, Settings, frame_is_meshed, mesh_frame
from .povray import (FFMPEG, FFMPEG_PACKAGE, POVRAY, POVRAY_PACKAGE, join_gif, join_video,
                     missing_tool_message, render_frame, render_is_current)


def _frames(n: int) -> str:
    """``1 frame``, ``3 frames``."""
    return f"{n} frame{'s' * (n != 1)}"

def _mesh_one(k, threads, out, settings, force):
    return mesh_frame(out, k, settings, force=force)


def _render_one(k, threads, out, width, height, antialias, force):
    return render_frame(out, k, width, height, antialias, threads=threads, force=force)


def _jobs(args) -> int:
    return args.jobs if args.jobs and args.jobs > 0 else cores()


def _where(args) -> str:
    """Where the frames run, for the first progress line."""
    if getattr(args, "scheduler", None):
        return f"on the Dask cluster at {args.scheduler}"
    return f"up to {_jobs(args)} jobs"


def remove_stale_temporaries(folder) -> int:
    """Remove the hidden temporary files that a killed ``mesh`` or ``render`` worker left
    (:data:`~sphsolid.io.layout.DERIVED_TEMPORARY`): a worker stopped by SIGKILL cannot
    remove its own, and a later run skips finished frames, so nothing else would. Only
    names of that shape are touched. Returns how many were removed."""
    n = 0
    folder = Path(folder)
    if folder.is_dir():
        for p in folder.iterdir():
            if layout.DERIVED_TEMPORARY.match(p.name) and p.is_file():
                p.unlink(missing_ok=True)
                n += 1
    return n


def remove_mesh_and_render_files(folder) -> None:
    """The files ``mesh``/``render`` wrote in ``folder``, and the folder if that empties it;
    any other file there is the user's and stays (``sphsolid run --overwrite`` of a run)."""
    folder = Path(folder)
    for f in folder.iterdir():
        if f.is_file() and layout.DERIVED_FILE.match(f.name):
            f.unlink()
    if not any(folder.iterdir()):
        folder.rmdir()


def run_folders(out) -> list:
    """The run folders ``sphsolid mesh OUT`` and ``render OUT`` work on: OUT itself when it
    holds a run (its ``scene.toml``), else every direct subfolder that holds one, in name
    order, so that ``sphsolid run scenes/duck_stream.toml`` (which writes to the scene's
    ``out/duck_stream``) followed by ``sphsolid mesh out/`` meshes that run. When neither
    holds a run, OUT itself (and its error message)."""
    out = Path(out)
    if (out / layout.SCENE).is_file() or not out.is_dir():
        return [out]
    subs = sorted(p for p in out.iterdir() if p.is_dir() and (p / layout.SCENE).is_file())
    return subs or [out]


def _each_run(args, check, one_run) -> int:
    """``check()`` (the options, once), then ``one_run(out)`` for each of
    :func:`run_folders` of ``args.out``; the first that fails ends the command. SIGTERM
    stops like Ctrl-C: ``cli.main`` runs every command under ``io.interrupt.handled``."""
    try:
        check()
        for out in run_folders(args.out):
            one_run(out)
    except KeyboardInterrupt:
        raise Interrupted("interrupted; finished frames are kept and the next run resumes "
                          "from them") from None
    except OSError as exc:
        raise OutputError(f"cannot write output: {exc}") from None
    return ExitCode.OK


def mesh_command(args) -> int:
    def check():
        if not 0.0 < args.iso < 1.0:
            raise UsageError(f"--iso {args.iso:g}: must lie strictly between 0 and 1 "
                             f"(a fraction of the interior colour value)")
        if not 0.05 <= args.grid <= 2.0:
            raise UsageError(f"--grid {args.grid:g}: must lie in [0.05, 2] particle spacings")

    def mesh_one_run(out):
        run = RunOutput(out)
        frames = run.select(args.frames)
        remove_stale_temporaries(run.mesh_dir())
        settings = Settings(iso=args.iso, grid=args.grid, solids=args.solids,
                            smoothing=args.smoothing, normal_smoothing=args.normal_smoothing)
        progress = FrameProgress("mesh", len(frames), quiet=args.quiet)
        progress.message(f"sphsolid mesh: {_frames(len(frames))} of {run.out} -> "
                         f"{run.mesh_dir()}: iso {settings.iso:g}, grid {settings.grid:g} d "
                         f"= {settings.grid * run.d:.4g} m, smoothing {settings.smoothing} "
                         f"(normals {settings.normal_smoothing}), solids from meshes: "
                         f"{settings.solids}; {_where(args)}")
        todo = [k for k in frames if args.force or not frame_is_meshed(run, k, settings)]
        for k in sorted(set(frames) - set(todo)):
            progress.frame_done(k, True)
        results = run_frames(_mesh_one, todo, {"out": str(run.out.resolve()),
                                               "settings": settings, "force": args.force},
                             _jobs(args), progress, args.scheduler)
        made = sum(not r["skipped"] for r in results)
        progress.message(f"{made} frame{'s' * (made != 1)} meshed, {len(frames) - made} "
                         f"already meshed (--force remeshes them)")

    return _each_run(args, check, mesh_one_run)


def render_command(args) -> int:
    def check():
        # a usage error first, whatever is installed: a bad --width is exit 2 with or
        # without POV-Ray
        if args.width < 16 or args.height < 16 or args.width > 16384 or args.height > 16384:
            raise UsageError("--width and --height must lie in [16, 16384] pixels")
        if shutil.which(POVRAY) is None:
            raise ToolError(missing_tool_message(POVRAY, POVRAY_PACKAGE))
        if args.video and shutil.which(FFMPEG) is None:
            raise ToolError(missing_tool_message(FFMPEG, FFMPEG_PACKAGE) + " (or drop --video)")

    def render_one_run(out):
        run = RunOutput(out)
        frames = run.select(args.frames)
        remove_stale_temporaries(run.mesh_dir())
        remove_stale_temporaries(run.out / layout.RENDER)
        progress = FrameProgress("render", len(frames), quiet=args.quiet)
        progress.message(f"sphsolid render: {_frames(len(frames))} of {run.out} -> "
                         f"{run.out / layout.RENDER}: {args.width}x{args.height}, antialias "
                         f"{args.antialias:g}; {_where(args)} "
                         f"(frames without meshes are meshed first)")
        todo = [k for k in frames if args.force or not render_is_current(
            run, k, args.width, args.height, args.antialias)]
        for k in sorted(set(frames) - set(todo)):
            progress.frame_done(k, True)
        results = run_frames(_render_one, todo,
                             {"out": str(run.out.resolve()), "width": args.width,
                              "height": args.height, "antialias": args.antialias,
                              "force": args.force}, _jobs(args), progress, args.scheduler)
        made = sum(not r["skipped"] for r in results)
        progress.message(f"{made} frame{'s' * (made != 1)} rendered, {len(frames) - made} "
                         f"already rendered (--force renders them again)")
        if args.video:
            dst = join_video(run.out, frames, run.scene.simulation.fps)
            progress.message(f"video: {dst}")
        if args.gif:
            dst = join_gif(run.out, frames, run.scene.simulation.fps, args.gif_width)
            progress.message(f"GIF: {dst}")

    return _each_run(args, check, render_one_run)
