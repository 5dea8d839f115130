"""The names of the files in a run's output folder OUT (the README's Output table).

``run`` writes the frames, the record, the resolved scene, the checkpoint and the walls;
``mesh`` and ``render`` add ``meshes/`` and ``render/``. Every module that reads or
writes one of these files takes its name from here.
"""
from __future__ import annotations

import re
from pathlib import Path

#: folder of the particle frames
PARTICLES = "particles"
#: one particle frame, in :data:`PARTICLES`
FRAME = "frame_{k:05d}.vtu"
FRAME_GLOB = "frame_*.vtu"
FRAME_RE = re.compile(r"^frame_(\d+)\.vtu$")
#: ParaView's list of the frames and their times
PVD = "particles.pvd"
WALLS = "walls.vtu"
#: the resolved scene; a folder holding one is a run for ``mesh`` and ``render``
SCENE = "scene.toml"
RUN_RECORD = "run.json"
CHECKPOINT = "checkpoint.npz"
#: the particles named in an instability
FAILURE_DUMP = "failure_dump.vtu"

#: what a run writes in OUT
RUN_FILES = (PARTICLES, FAILURE_DUMP, RUN_RECORD, PVD, WALLS, SCENE, CHECKPOINT)
#: the temporary name ``io.files.atomic_write`` gives a file of a run while writing it
RUN_TEMPORARY = re.compile(r"^\.(frame_\d+|checkpoint|run|particles|scene|walls"
                           r"|failure_dump)\..+")

#: folder of the surfaces (``sphsolid mesh``)
MESHES = "meshes"
#: one surface of one phase: ``MESH.format(name=..., k=..., ext="ply" | "obj" | "inc")``
MESH = "{name}_{k:05d}.{ext}"
MESH_EXTS = ("ply", "obj", "inc")
#: a frame's mesh record (in :data:`MESHES`) and its picture's files (in :data:`RENDER`)
FRAME_FILE = "frame_{k:05d}.{ext}"
#: folder of the pictures (``sphsolid render``)
RENDER = "render"
#: the PNGs as ffmpeg numbers them
RENDER_FRAMES = "frame_%05d.png"
VIDEO = "video.mp4"
GIF = "video.gif"
#: what ``mesh`` and ``render`` write in a run's folder
DERIVED = (MESHES, RENDER)
#: the hidden temporary files of ``mesh`` and ``render``: ``io.files.atomic_write``'s
#: ``.NAME.XXXXXXXX.EXT`` and the renderer's ``.frame_NNNNN.part.*``
DERIVED_TEMPORARY = re.compile(r"^\.(.+_\d{5}|frame_\d{5}|video)\.(\w{8}\.(ply|obj|inc|json|pov)"
                               r"|part\.(png|pov-state|mp4))$")
#: every name ``mesh`` and ``render`` give their files, temporaries included (a superset
#: of :data:`DERIVED_TEMPORARY`)
DERIVED_FILE = re.compile(r"^\.?([\w-]+_\d{5}|frame_\d{5}|video)(\.\w{8})?"
                          r"\.(ply|obj|inc|json|pov|png|mp4|gif|part\.(?:png|mp4|gif|pov-state))$")


def frame_path(out, k: int) -> Path:
    """``OUT/particles/frame_NNNNN.vtu``."""
    return Path(out) / PARTICLES / FRAME.format(k=k)


def is_run(out) -> bool:
    """OUT holds a run's record or frames (a run, finished or not)."""
    out = Path(out)
    return (out / RUN_RECORD).exists() or (out / PARTICLES).exists()


def mesh_path(out, name: str, k: int, ext: str) -> Path:
    """``OUT/meshes/<name>_NNNNN.<ext>``."""
    return Path(out) / MESHES / MESH.format(name=name, k=k, ext=ext)


def mesh_record_path(out, k: int) -> Path:
    """``OUT/meshes/frame_NNNNN.json``."""
    return Path(out) / MESHES / FRAME_FILE.format(k=k, ext="json")


def part_path(path) -> Path:
    """The hidden name ``.STEM.part.EXT`` beside ``path`` under which an external tool
    (POV-Ray, ffmpeg) writes a file that is then renamed to ``path``."""
    path = Path(path)
    return path.with_name(f".{path.stem}.part{path.suffix}")


def render_path(out, k: int, ext: str = "png") -> Path:
    """``OUT/render/frame_NNNNN.<ext>`` (png, pov, json)."""
    return Path(out) / RENDER / FRAME_FILE.format(k=k, ext=ext)
