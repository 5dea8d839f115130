"""Command line: parse -> load scene -> assemble -> run. No physics here.

A command returns :attr:`ExitCode.OK` or raises a :class:`~sphsolid.errors.CommandError`,
which :func:`main` prints as one line and turns into its exit code
(:class:`~sphsolid.errors.ExitCode` lists them, and so does the README).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from . import __version__
from .advice import run_end_notes, scene_notes
from .errors import CommandError, ExitCode, Interrupted, OutputError, RunUnstable
from .io import layout


def _err(msg: str) -> None:
    print(f"sphsolid: error: {msg}", file=sys.stderr)


def _load(args):
    from .assemble import assemble
    from .scene import load_scene

    scene = load_scene(args.scene, args.set or ())
    return scene, assemble(scene, args.scene)


def cmd_validate(args) -> int:
    from .estimate import first_time_step
    from .simulation import frame_times
    from .step import build_passes

    scene, asm = _load(args)
    passes = build_passes(scene, asm)
    dt, which, limits = first_time_step(scene, asm, passes)
    if dt < scene.simulation.time_step.min:
        from .scene import SceneError

        raise SceneError(args.scene, "simulation.time_step.min",
                         f"the first time step would be {dt:.3e} s ({which} limit), below "
                         f"time_step.min = {scene.simulation.time_step.min:.3e} s: the run "
                         f"would stop at once")
    st = asm.state
    print(f"scene            {args.scene}: valid")
    print(f"particle spacing d = {asm.d:.6g} m; support H = {asm.H:.6g} m "
          f"({scene.simulation.support_ratio:g} d); smoothing length h = {asm.h:.6g} m")
    print(f"kernel set       {asm.kernels.name}; density model {scene.simulation.density_model}")
    print(f"particles        {st.n - st.n_boundary} moving, {st.n_boundary} wall "
          f"(Akinci volumes x {asm.wall_calibration:.4f} flat-wall calibration)")
    from collections import Counter

    held = Counter(asm.state.body[asm.held].tolist() if asm.held is not None else ())
    for k, b in enumerate(asm.bodies):
        print(f"  body {b.name!r:<14s} {b.kind:<6s} {b.material!r:<10s} {b.count:8d} particles, "
              f"{b.mass:.4g} kg each, rho0 {b.rest_density:g} kg/m^3, "
              f"total {b.mass * b.count:.4g} kg" + (f"; {held[k]} held" if held[k] else ""))
    for e in asm.emitters:
        spec, n = e.spec, len(e.disc)
        flux = n * e.mass / e.period
        full = e.budget / n * e.period  # s from the jet's opening to its budget
        print(f"  emitter {spec.name!r:<11s} {spec.pattern:<9s} {n:3d} sites, "
              f"{flux:.4g} kg/s ({n / e.period:.4g} particles/s), {e.budget} particles "
              f"by t ~ {spec.start + full:.4g} s")
    if asm.c is not None and scene.physics.pressure.model == "dfsph":
        print(f"speed of sound   c = {asm.c:.4g} m/s ({asm.c_source}): the artificial "
              f"viscosity's; DFSPH solves for the pressure")
    elif asm.c is not None:
        print(f"speed of sound   c = {asm.c:.4g} m/s ({asm.c_source}); "
              f"linear EOS k = c^2 = {asm.c ** 2:.4g} m^2/s^2")
    else:
        print("speed of sound   none: the scene has no [physics.pressure]")
    detail = ", ".join(f"{k} {v:.3e} s" for k, v in sorted(limits.items(), key=lambda kv: kv[1]))
    frames = frame_times(scene.simulation.end_time, scene.simulation.fps)
    print(f"time step        ~{dt:.3e} s, set by the {which} limit ({detail})")
    # numbered as run's progress numbers them: frame 0 is the start, then 1 .. n
    last = len(frames) - 1
    print(f"frames           0 to {last}: the start and {last} more "
          f"({scene.simulation.fps:g} fps over {scene.simulation.end_time:g} s), "
          f"~{(1.0 / scene.simulation.fps) / dt:.0f} steps per frame")
    print(f"passes           {', '.join(p.name for p in passes)}")
    mem = asm.memory_bytes()
    print(f"memory           ~{mem / 2 ** 20:.1f} MiB estimated")
    if args.estimate:
        from .estimate import describe, estimate

        threads = args.threads if args.threads is not None else scene.simulation.threads
        print(f"wall time        {describe(estimate(scene, asm, dt, threads))}")
    else:
        print("wall time        --estimate times a few steps on this machine to estimate it")
    for note in scene_notes(scene):
        print(f"note             {note}")
    return ExitCode.OK


def _checkpoint_to_resume(out: Path):
    """--resume: ``(checkpoint, fresh)``. The checkpoint of OUT's run, or None where OUT
    holds no run yet, or a run stopped before its first checkpoint (``fresh``: at most
    frame 0 written, which the new run writes again, so a run stopped while frame 0 was
    made, Numba's compilation included, can be resumed): it starts afresh. A run with
    later frames but no checkpoint is refused: starting over would replace its frames."""
    from . import checkpoint

    if (out / layout.CHECKPOINT).exists():
        return checkpoint.read(out / layout.CHECKPOINT), False
    if layout.is_run(out):
        pdir = out / layout.PARTICLES
        frames = sorted(pdir.glob(layout.FRAME_GLOB)) if pdir.is_dir() else []
        if all(p.name == layout.FRAME.format(k=0) for p in frames):
            return None, True
        raise checkpoint.CheckpointError(f"{out} holds a run but no {layout.CHECKPOINT} to "
                                         f"resume from; pass --overwrite to start over")
    return None, False


def cmd_run(args) -> int:
    from .io.progress import Progress
    from .scene import dump_scene
    from .simulation import Run, Simulation, frame_times, modules_to_compile, prepare_out
    from .io import interrupt
    from .step import Unstable, build_passes
    from .surface.jobs import set_threads

    scene, asm = _load(args)
    interrupt.check()  # a stop swallowed while libraries were imported
    set_threads(args.threads if args.threads is not None else scene.simulation.threads)
    out = Path(args.out or scene.output.dir)
    resume = None
    try:
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out {out} is a file, not a folder; choose another --out")
        resume, fresh = _checkpoint_to_resume(out) if args.resume else (None, False)
        if resume is None:
            prepare_out(out, args.overwrite or fresh, args.scene)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(str(exc)) from None
    n_frames = len(frame_times(scene.simulation.end_time, scene.simulation.fps)) - 1
    progress = Progress(n_frames, scene.simulation.end_time, quiet=args.quiet)
    passes = build_passes(scene, asm)
    progress.message(f"sphsolid: {args.scene} -> {out}: {asm.state.n - asm.state.n_boundary} "
                     f"particles, {asm.state.n_boundary} wall particles; "
                     f"passes: {', '.join(p.name for p in passes)}")
    for note in scene_notes(scene):
        progress.message(f"note: {note}")
    if modules_to_compile(passes):  # the first progress line comes after the compilation
        progress.message("compiling the kernels (Numba, once per machine: up to about half "
                         "a minute; later runs load them from Numba's cache)")
    sim = Simulation(scene, asm)
    run = None
    try:
        run = Run(sim, out, dump_scene(scene), progress, resume=resume)
        if resume is not None:
            progress.message(f"resuming after frame {run.first - 1} "
                             f"(t = {sim.t:.6g} s, step {sim.steps})")
            gone = [k for k in range(run.first) if run.writer is not None
                    and not run.writer.frame_path(k).exists()]
            if gone:  # a resumed run writes only later frames
                progress.message(f"note: frame{'s' * (len(gone) > 1)} "
                                 f"{', '.join(map(str, gone[:10]))}"
                                 f"{' ...' if len(gone) > 10 else ''} of {out} "
                                 f"{'are' if len(gone) > 1 else 'is'} missing; a resumed "
                                 f"run does not write {'them' if len(gone) > 1 else 'it'} "
                                 f"again (--overwrite runs from the start)")
        run.execute()
    except CommandError:  # a checkpoint that does not fit the scene
        progress.close()
        raise
    except Unstable as exc:
        f = run.failure
        dump = f"; dump in {out / f['dump']}" if f["particle_ids"] else ""
        progress.close()
        raise RunUnstable(f"{args.scene}: unstable at t = {f['time']:.6g} s, step "
                          f"{f['step']}: {exc} [quantity: {f['quantity']}; particle ids "
                          f"{f['particle_ids'][:10]}"
                          f"{' ...' if len(f['particle_ids']) > 10 else ''}]{dump}; "
                          f"{len(run.frames)} finished frames kept in {out}") from None
    except KeyboardInterrupt:
        kept = len(run.frames) if run is not None else 0
        progress.close()
        raise Interrupted(f"interrupted at t = {sim.t:.6g} s; {kept} finished frames kept "
                          f"in {out}") from None
    except OSError as exc:
        progress.close()
        raise OutputError(f"cannot write output: {exc}") from None
    progress.message(run.summary())
    for kind, text in run_end_notes(run.frames, sim.state.n - sim.state.n_boundary,
                                    scene.container.type):
        progress.message(f"note: {text}" if kind == "note" else text)
    return ExitCode.OK


def _bounds(meta) -> list:
    bounds = []
    if meta.get("choices"):
        bounds.append("one of " + ", ".join(meta["choices"]))
    if meta.get("lo") is not None:
        bounds.append((">" if meta.get("lo_open") else ">=") + f" {meta['lo']:g}")
    if meta.get("hi") is not None:
        bounds.append(f"<= {meta['hi']:g}")
    return bounds


def _toml_literal(value) -> str:
    """A default as a scene file writes it (``true``, ``"cubic"``, ``[0.0, 0.0, -9.81]``)."""
    if value is None:
        return "unset"
    if value == "(required)":
        return "required"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, (tuple, list)):
        return "`[" + ", ".join(_toml_literal(v).strip("`") for v in value) + "]`"
    return f"`{value!r}`"


def keys_markdown() -> str:
    """``docs/scenes.md``: every scene key, one table per scene table, from the schema."""
    from .scene import iter_keys

    lines = ["# Scene keys", "",
             "Every key a scene file (TOML) may set, with its unit (SI), default and bounds.",
             "This page is made by `sphsolid keys --markdown > docs/scenes.md` from the "
             "schema", "(`sphsolid/scene/schema.py`); a test fails when it is out of date. "
             "The README's", "tutorial shows a complete scene, `scenes/submerged_sphere.toml`. "
             "A `[physics.*]`", "table turns its effect on: a scene without it does not "
             "simulate that effect.", "Bodies may touch but not overlap, except that a solid "
             "placed inside a fluid body", "carves its particles out: the fluid fills around "
             "it.", ""]
    table = None
    for key, tname, default, unit, meta, doc in iter_keys():
        head, _, name = key.rpartition(".")
        if head != table:
            table = head
            title = "[[" + head[:-2] + "]]" if head.endswith("[]") else f"[{head}]"
            if head.endswith("[]."):
                title = "[[" + head[:-3] + "]]"
            lines += ["", f"## `{title}`", "", "| key | unit | type | default | bounds | "
                      "meaning |", "|---|---|---|---|---|---|"]
        cell = " ".join(str(doc).split()).replace("|", "\\|")
        lines.append(f"| `{name}` | {unit} | {tname} | {_toml_literal(default)} | "
                     f"{'; '.join(_bounds(meta))} | {cell} |")
    return "\n".join(lines).replace("\n\n\n", "\n\n") + "\n"


def cmd_keys(args) -> int:
    from .scene import iter_keys

    if args.markdown:
        sys.stdout.write(keys_markdown())
        return ExitCode.OK
    for key, tname, default, unit, meta, doc in iter_keys():
        bounds = _bounds(meta)
        unit_s = f" [{unit}]" if unit else ""
        print(f"{key}{unit_s}: {tname}, default {default!r}"
              f"{'; ' + '; '.join(bounds) if bounds else ''}. {doc}")
    return ExitCode.OK


def cmd_mesh(args) -> int:
    from .surface.commands import mesh_command

    return mesh_command(args)


def cmd_render(args) -> int:
    from .surface.commands import render_command

    return render_command(args)


def _count(lowest: int):
    """argparse type: a whole number >= ``lowest`` (else a usage error, exit 2)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < lowest:
            raise argparse.ArgumentTypeError(f"{value} is below {lowest}")
        return value
    return parse


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value >= 0.0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number >= 0")
    return value


def _frame_range(text: str) -> str:
    """argparse type for --frames: A:B, A:, :B or K with whole numbers (the range itself is
    checked against the run's frames later)."""
    import re

    if not re.fullmatch(r"\s*(\d+\s*:\s*\d*|:\s*\d+|\d+)\s*", text):
        raise argparse.ArgumentTypeError(f"{text!r}: expected A:B, A:, :B or K "
                                         f"(frame numbers)")
    a, _, b = text.partition(":")
    if a.strip() and b.strip() and int(b) <= int(a):  # empty whatever the run holds
        raise argparse.ArgumentTypeError(f"{text!r}: an empty range (A:B means frames A to "
                                         f"B-1, so B must exceed A)")
    return text


def _set_item(text: str) -> str:
    """argparse type for --set: KEY=VALUE with a non-empty KEY (the key and value themselves
    are checked against the scene's schema when it is loaded, exit 3)."""
    key, eq, _ = text.partition("=")
    if not eq or not key.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, e.g. "
                                         f"simulation.end_time=0.5")
    return text


DESCRIPTION = ("Simulate deformable solids in fluids with SPH: run a scene (a TOML file),\n"
               "then mesh and render its frames.")
EPILOG = """example:
  sphsolid run scenes/duck_stream.toml      # frames in out/duck_stream/particles/
  sphsolid mesh out/                         # surfaces in out/duck_stream/meshes/
  sphsolid render out/                       # pictures (needs POV-Ray)

'sphsolid COMMAND --help' lists a command's options; 'sphsolid keys' every scene key."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sphsolid", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"sphsolid {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def scene_args(sp):
        sp.add_argument("scene", help="scene file (TOML)")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE", type=_set_item,
                        help="override a scene key, e.g. --set simulation.end_time=0.5")

    r = sub.add_parser("run", help="run a scene, writing frames to OUT")
    scene_args(r)
    r.add_argument("--out", help="output folder (default: the scene's output.dir)")
    r.add_argument("--threads", type=_count(0),
                   help="Numba threads, 0 for all cores (default: the scene's "
                        "simulation.threads, else all cores)")
    again = r.add_mutually_exclusive_group()
    again.add_argument("--overwrite", action="store_true", help="replace a run already in OUT")
    again.add_argument("--resume", action="store_true",
                       help="continue the run in OUT from its last checkpoint (a new run if "
                            "OUT holds none); only simulation.end_time and threads may change")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=cmd_run)
    v = sub.add_parser("validate", help="check a scene and print what the run would do")
    scene_args(v)
    v.add_argument("--estimate", action="store_true",
                   help="estimate the run's wall time: its particle-steps times a cost "
                        "timed now on a small block of the scene's fluid (a few seconds; "
                        "longer where Numba must compile first)")
    v.add_argument("--threads", type=_count(0), default=None,
                   help="Numba threads the estimate assumes (default: the scene's "
                        "simulation.threads; 0 for all cores)")
    v.set_defaults(func=cmd_validate)
    k = sub.add_parser("keys", help="list every scene key with unit, default and bounds")
    k.add_argument("--markdown", action="store_true",
                   help="as Markdown tables, one per scene table (docs/scenes.md)")
    k.set_defaults(func=cmd_keys)
    from .surface import (DEFAULT_GRID, DEFAULT_ISO, DEFAULT_NORMAL_SMOOTHING,  # plain numbers:
                          DEFAULT_SMOOTHING)  # no Numba import here

    def frames_args(sp):
        sp.add_argument("out", help="output folder of a run (sphsolid run ... --out OUT), or "
                                    "a folder of such folders (out/: every run in it)")
        sp.add_argument("--frames", metavar="A:B", type=_frame_range,
                        help="frames A..B-1 (A:, :B or one frame K; default: all)")
        sp.add_argument("--jobs", type=_count(0), default=0,
                        help="frames in parallel (default: one per core)")
        sp.add_argument("--force", action="store_true",
                        help="redo frames already done (default: skip them, so a stopped "
                             "job resumes)")
        sp.add_argument("--quiet", action="store_true", help="no progress lines")
        sp.add_argument("--scheduler", metavar="ADDRESS",
                        help="send the frames to the Dask cluster at ADDRESS (e.g. "
                             "tcp://host:8786) instead of local processes; its workers need "
                             "sphsolid and the run's folder at the same path")

    m = sub.add_parser("mesh", help="surface meshes per frame: OUT/meshes/<name>_NNNNN."
                                    "{ply,obj,inc}")
    frames_args(m)
    m.add_argument("--iso", type=float, default=DEFAULT_ISO,
                   help="iso level of the colour field, a fraction of its interior value "
                        f"(default {DEFAULT_ISO:g})")
    m.add_argument("--grid", type=float, default=DEFAULT_GRID,
                   help=f"grid spacing in particle spacings d (default {DEFAULT_GRID:g})")
    m.add_argument("--solids", choices=("skin", "field"), default="skin",
                   help="solids built from a mesh file: skin = their own mesh carried by "
                        "the particles (default), field = colour-field iso-surface")
    m.add_argument("--smoothing", type=_count(0), default=DEFAULT_SMOOTHING, metavar="N",
                   help="feature-weighted Laplacian smoothing iterations of the fluid "
                        f"surfaces (default {DEFAULT_SMOOTHING}; 0: raw marching cubes)")
    m.add_argument("--normal-smoothing", type=_count(0), default=DEFAULT_NORMAL_SMOOTHING,
                   metavar="N", help="smoothing iterations of the fluid surfaces' normals "
                                     f"(default {DEFAULT_NORMAL_SMOOTHING})")
    m.set_defaults(func=cmd_mesh)
    rd = sub.add_parser("render", help="POV-Ray pictures per frame: OUT/render/frame_NNNNN.png")
    frames_args(rd)
    rd.add_argument("--width", type=_count(1), default=640, help="pixels (default 640)")
    rd.add_argument("--height", type=_count(1), default=480, help="pixels (default 480)")
    rd.add_argument("--antialias", type=_non_negative, default=0.0, metavar="THRESHOLD",
                    help="POV-Ray adaptive anti-aliasing threshold, e.g. 0.3 (default 0: off)")
    rd.add_argument("--video", action="store_true",
                    help="also join the frames into OUT/render/video.mp4 with ffmpeg")
    rd.add_argument("--gif", action="store_true",
                    help="also join the frames into a looping OUT/render/video.gif (no "
                         "ffmpeg needed)")
    rd.add_argument("--gif-width", type=_count(16), default=None, metavar="PIXELS",
                    help="scale the GIF's frames to this width (default: the render's)")
    rd.set_defaults(func=cmd_render)
    return p


def main(argv=None) -> int:
    """The command line; returns the exit code. A stop whose handler runs while
    ``interrupt.handled`` restores the caller's handlers (after the command's own
    handling) would leave this function as a KeyboardInterrupt, and Python would then end
    the process by SIGINT (-2) instead of 130: it is taken here too."""
    said = []  # the error line of the command, once printed
    try:
        return int(_main(argv, said))
    except KeyboardInterrupt:
        if not said:  # the command's own line, if it wrote one, says it already
            _err("interrupted")
        return int(ExitCode.INTERRUPTED)


def _main(argv, said: list) -> int:
    from .io import interrupt

    with interrupt.handled():  # first: a Ctrl-C from here on ends in one line
        try:
            args = build_parser().parse_args(argv)
            rc = args.func(args)
            sys.stdout.flush()  # here, not at exit: a closed pipe is then caught below
            return rc
        except CommandError as exc:  # every expected failure: one line and its code
            said.append(exc)
            _err(str(exc))
            return exc.code
        except KeyboardInterrupt:  # before a command's own handling (start-up): no output yet
            said.append(None)
            _err("interrupted before any frame was written")
            return ExitCode.INTERRUPTED
        except BrokenPipeError:
            # the reader of our standard output left (``sphsolid keys | head``): stop
            # quietly; what is still buffered goes to /dev/null, not into a traceback
            import os

            try:
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
            except (OSError, ValueError, AttributeError):  # stdout not a file (embedded use)
                pass
            return ExitCode.OK
