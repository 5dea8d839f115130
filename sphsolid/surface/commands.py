"""``sphsolid mesh OUT`` and ``sphsolid render OUT``: argument handling and exit codes.

``sphsolid/cli.py`` owns the parsers and the exit-code table; this module does the work:
pick the frames, run them in parallel (:mod:`.jobs`), report, and turn every expected
failure into one line on stderr and its exit code (3 input, 5 output, 7 external tool,
130 interrupted).
"""
from __future__ import annotations

import re
import shutil

from .jobs import FrameProgress, cores, run_frames
from .meshing import InputError, RunOutput, Settings, frame_is_meshed, mesh_frame
from .povray import (FFMPEG, FFMPEG_PACKAGE, POVRAY, POVRAY_PACKAGE, ToolError, join_video,
                     missing_tool_message, render_frame, render_is_current)


def _mesh_one(k, threads, out, settings, force):
    return mesh_frame(out, k, settings, force=force)


def _render_one(k, threads, out, width, height, antialias, force):
    return render_frame(out, k, width, height, antialias, threads=threads, force=force)


def _guarded(body):
    from .. import cli

    # SIGTERM stops like Ctrl-C: cli.main runs every command under io.interrupt.handled
    try:
        return body(cli)
    except InputError as exc:
        cli._err(str(exc))
        return cli.EXIT_SCENE
    except ToolError as exc:
        cli._err(str(exc))
        return cli.EXIT_TOOL
    except KeyboardInterrupt:
        cli._err("interrupted; finished frames are kept and the next run resumes from them")
        return cli.EXIT_INTERRUPTED
    except OSError as exc:
        cli._err(f"cannot write output: {exc}")
        return cli.EXIT_OUTPUT


def _jobs(args) -> int:
    return args.jobs if args.jobs and args.jobs > 0 else cores()


_STALE = re.compile(r"^\.(.+_\d{5}|frame_\d{5}|video)\.(\w{8}\.(ply|obj|inc|json|pov)"
                    r"|part\.(png|pov-state|mp4))$")


def remove_stale_temporaries(folder) -> int:
    """Remove the hidden temporary files that a killed ``mesh`` or ``render`` worker left
    (``io.files.atomic_write``'s ``.NAME.XXXXXXXX.EXT`` and the renderer's
    ``.frame_NNNNN.part.*``): a worker stopped by SIGKILL cannot remove its own, and a
    later run skips finished frames, so nothing else would (found in review, session 12).
    Only names of that shape are touched. Returns how many were removed."""
    from pathlib import Path

    n = 0
    folder = Path(folder)
    if folder.is_dir():
        for p in folder.iterdir():
            if _STALE.match(p.name) and p.is_file():
                p.unlink(missing_ok=True)
                n += 1
    return n


#: every name ``mesh`` and ``render`` give their files, temporaries included (a superset
#: of :data:`_STALE`)
_MADE = re.compile(r"^\.?([\w-]+_\d{5}|frame_\d{5}|video)(\.\w{8})?"
                   r"\.(ply|obj|inc|json|pov|png|mp4|part\.png|part\.pov-state)$")


def remove_mesh_and_render_files(folder) -> None:
    """The files ``mesh``/``render`` wrote in ``folder``, and the folder if that empties it;
    any other file there is the user's and stays (``sphsolid run --overwrite`` of a run)."""
    from pathlib import Path

    folder = Path(folder)
    for f in folder.iterdir():
        if f.is_file() and _MADE.match(f.name):
            f.unlink()
    if not any(folder.iterdir()):
        folder.rmdir()


def run_folders(out) -> list:
    """The run folders ``sphsolid mesh OUT`` and ``render OUT`` work on: OUT itself when it
    holds a run (its ``scene.toml``), else every direct subfolder that holds one, in name
    order, so that ``sphsolid run scenes/duck_stream.toml`` (which writes to the scene's
    ``out/duck_stream``) followed by ``sphsolid mesh out/`` meshes that run. When neither
    holds a run, OUT itself (and its error message)."""
    from pathlib import Path

    out = Path(out)
    if (out / "scene.toml").is_file() or not out.is_dir():
        return [out]
    subs = sorted(p for p in out.iterdir() if p.is_dir() and (p / "scene.toml").is_file())
    return subs or [out]


def _each_run(args, check, one_run) -> int:
    """Under :func:`_guarded`: ``check(cli)`` (the options, once), then ``one_run(cli,
    out)`` for each of :func:`run_folders` of ``args.out``; the first that fails ends the
    command with its code."""
    def body(cli):
        rc = check(cli)
        if rc != cli.EXIT_OK:
            return rc
        for out in run_folders(args.out):
            rc = one_run(cli, out)
            if rc != cli.EXIT_OK:
                return rc
        return cli.EXIT_OK

    return _guarded(body)


def mesh_command(args) -> int:
    def check(cli):
        if not 0.0 < args.iso < 1.0:
            cli._err(f"--iso {args.iso:g}: must lie strictly between 0 and 1 "
                     f"(a fraction of the interior colour value)")
            return cli.EXIT_USAGE
        if not 0.05 <= args.grid <= 2.0:
            cli._err(f"--grid {args.grid:g}: must lie in [0.05, 2] particle spacings")
            return cli.EXIT_USAGE
        return cli.EXIT_OK

    def mesh_one_run(cli, out):
        run = RunOutput(out)
        frames = run.select(args.frames)
        remove_stale_temporaries(run.mesh_dir())
        settings = Settings(iso=args.iso, grid=args.grid, solids=args.solids)
        progress = FrameProgress("mesh", len(frames), quiet=args.quiet)
        progress.message(f"sphsolid mesh: {len(frames)} frames of {run.out} -> "
                         f"{run.mesh_dir()}: iso {settings.iso:g}, grid {settings.grid:g} d "
                         f"= {settings.grid * run.d:.4g} m, solids from meshes: "
                         f"{settings.solids}; up to {_jobs(args)} jobs")
        todo = [k for k in frames if args.force or not frame_is_meshed(run, k, settings)]
        for k in sorted(set(frames) - set(todo)):
            progress.frame_done(k, True)
        results = run_frames(_mesh_one, todo, {"out": str(run.out), "settings": settings,
                                               "force": args.force}, _jobs(args), progress)
        made = sum(not r["skipped"] for r in results)
        progress.message(f"{made} frame{'s' * (made != 1)} meshed, {len(frames) - made} "
                         f"already meshed (--force remeshes them)")
        return cli.EXIT_OK

    return _each_run(args, check, mesh_one_run)


def render_command(args) -> int:
    def check(cli):
        # a usage error first, whatever is installed (before, review session 14: without
        # POV-Ray a bad --width exited 7)
        if args.width < 16 or args.height < 16 or args.width > 16384 or args.height > 16384:
            cli._err("--width and --height must lie in [16, 16384] pixels")
            return cli.EXIT_USAGE
        if shutil.which(POVRAY) is None:
            cli._err(missing_tool_message(POVRAY, POVRAY_PACKAGE))
            return cli.EXIT_TOOL
        if args.video and shutil.which(FFMPEG) is None:
            cli._err(missing_tool_message(FFMPEG, FFMPEG_PACKAGE) + " (or drop --video)")
            return cli.EXIT_TOOL
        return cli.EXIT_OK

    def render_one_run(cli, out):
        run = RunOutput(out)
        frames = run.select(args.frames)
        remove_stale_temporaries(run.mesh_dir())
        remove_stale_temporaries(run.out / "render")
        progress = FrameProgress("render", len(frames), quiet=args.quiet)
        progress.message(f"sphsolid render: {len(frames)} frames of {run.out} -> "
                         f"{run.out / 'render'}: {args.width}x{args.height}, antialias "
                         f"{args.antialias:g}; up to {_jobs(args)} jobs "
                         f"(frames without meshes are meshed first)")
        todo = [k for k in frames if args.force or not render_is_current(
            run, k, args.width, args.height, args.antialias)]
        for k in sorted(set(frames) - set(todo)):
            progress.frame_done(k, True)
        results = run_frames(_render_one, todo,
                             {"out": str(run.out), "width": args.width, "height": args.height,
                              "antialias": args.antialias, "force": args.force},
                             _jobs(args), progress)
        made = sum(not r["skipped"] for r in results)
        progress.message(f"{made} frame{'s' * (made != 1)} rendered, {len(frames) - made} "
                         f"already rendered (--force renders them again)")
        if args.video:
            dst = join_video(run.out, frames, run.scene.simulation.fps)
            progress.message(f"video: {dst}")
        return cli.EXIT_OK

    return _each_run(args, check, render_one_run)
