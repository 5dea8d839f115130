"""Checkpoints: ``OUT/checkpoint.npz`` after every written frame, so ``run --resume`` goes on.

What a checkpoint holds is everything that evolves during a run; everything else is
rebuilt from the scene (``assemble`` is deterministic), so that "run to frame N+M"
equals "run to frame N, stop, resume, run to N+M" bit for bit:

* every ParticleState field, its first ``n`` entries (walls included), and ``n``,
  ``n_boundary``, ``next_id``: emitted particles, the fluid removed as outflow and the
  volumes the density pass updates are there;
* the clock: ``t``, ``steps``, the last ``dt`` and its limit, the frame index and time;
* the time-step statistics (min, max, sum, limited_by), the seconds per pass and those of
  the frame starts' renumbering;
* each emitter's count of particles emitted (``emitted``; whole layers follow from it);
* the per-frame health records and the PVD frame times (``run.json``, ``particles.pvd``);
* the fingerprint of the scene it belongs to, and a SHA-256 of all of the above.

Not saved, because every step rebuilds them before use: neighbour lists (a frame start
makes a fresh superset, so their order is the same in a resumed run), the elastic stress
and surface-tension work arrays, the time-step work arrays. The rest configuration of the
solids and the held particles' rest positions come from the assembly of the t = 0 state.

The fingerprint is a SHA-256 of the resolved scene without ``simulation.end_time``,
``simulation.threads`` and ``output.dir`` (none changes the trajectory up to a frame
both runs have, so a finished run can be extended with a later end_time), and of the
assembled t = 0 particles (so an edited mesh file is caught too).

The file is written under a temporary name, flushed to disk and renamed, like every
output file: a run killed at any moment leaves the previous checkpoint or the new one.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from . import __version__
from .errors import CommandError, ExitCode
from .io import layout
from .io.files import atomic_write
from .state import FIELDS

NAME = layout.CHECKPOINT
FORMAT = 3  # 2: the particle field ``id`` (storage is renumbered in cell order); 3: ``impulse``


class CheckpointError(CommandError):
    """A run cannot be resumed; the message is one line for the user."""

    code = ExitCode.RESUME


def fingerprinted_scene(scene) -> dict:
    """The resolved scene as the fingerprint sees it: as JSON data, less the keys that may
    change on ``--resume`` (end_time, threads, output.dir)."""
    from .scene import scene_to_dict

    data = scene_to_dict(scene)
    data["simulation"].pop("end_time", None)
    data["simulation"].pop("threads", None)
    data["output"].pop("dir", None)
    return json.loads(json.dumps(data))


def fingerprint(scene, asm) -> str:
    """SHA-256 of the scene (less end_time, threads, output.dir) and its t = 0 particles."""
    data = fingerprinted_scene(scene)
    h = hashlib.sha256(json.dumps(data, sort_keys=True).encode())
    s = asm.state
    h.update(np.array([s.n, s.n_boundary], dtype=np.int64).tobytes())
    for k in FIELDS:
        h.update(np.ascontiguousarray(getattr(s, k)).tobytes())
    return h.hexdigest()


def _digest(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write(path, sim, frame: int, frames: list, pvd_times: list, fp: str,
          wall_seconds: float, resumes: list) -> None:
    """Write the checkpoint of ``sim`` at frame ``frame`` (just written) to ``path``."""
    s = sim.state
    st = sim.dt_stats
    meta = {
        "format": FORMAT, "sphsolid": __version__, "fingerprint": fp,
        "frame": frame, "t_hex": float(sim.t).hex(), "steps": sim.steps,
        "dt_hex": float(sim.dt).hex(), "dt_limit": sim.dt_limit,
        "v_max_hex": float(sim.v_max).hex(), "clamp_count": sim.clamp_count,
        "open_clamp_count": sim.open_clamp_count, "outflow_count": sim.outflow_count,
        "next_id": s.next_id,
        "dt_min_hex": float(st["min"]).hex(), "dt_max_hex": float(st["max"]).hex(),
        "dt_sum_hex": float(st["sum"]).hex(), "limits": st["limits"],
        "timers": sim.timers, "first_call_timers": sim.first_call_timers,
        "cell_order_seconds": sim.cell_order_seconds,
        "frames": frames, "pvd_times": [[k, float(t).hex()] for k, t in pvd_times],
        "wall_seconds": wall_seconds, "resumes": resumes,
        "emitters": [[e.emitted_layers, e.emitted] for e in sim.asm.emitters],
        # the scene behind the fingerprint, so that a refused resume can name the key
        "scene": fingerprinted_scene(sim.scene),
    }
    arrays = {f"state_{k}": np.ascontiguousarray(getattr(s, k)) for k in FIELDS}
    arrays["counts"] = np.array([s.n, s.n_boundary], dtype=np.int64)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    arrays["digest"] = np.frombuffer(_digest(arrays).encode(), dtype=np.uint8)

    def write_fn(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())

    atomic_write(path, write_fn)


def read(path) -> dict:
    """The checkpoint at ``path``: {'meta': dict, 'counts': ..., 'state_<field>': ...}.

    Raises CheckpointError for a missing, truncated, corrupt or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint to resume from")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile, zlib, numpy format and OS errors alike
        raise CheckpointError(f"{path}: unreadable checkpoint (truncated or corrupt: "
                              f"{type(exc).__name__}: {exc}); run without --resume and "
                              f"with --overwrite to start over") from None
    if "meta" in arrays:  # an older format lacks fields: say so, not "not a checkpoint"
        try:
            fmt = json.loads(arrays["meta"].tobytes().decode()).get("format")
        except (ValueError, AttributeError):
            fmt = FORMAT  # corrupt: the digest check below says so
        if fmt != FORMAT:
            raise CheckpointError(f"{path}: checkpoint format {fmt!r} is not this version's "
                                  f"({FORMAT}); run without --resume and with --overwrite to "
                                  f"start over")
    expected = [f"state_{k}" for k in FIELDS] + ["counts", "meta", "digest"]
    missing = [k for k in expected if k not in arrays]
    if missing:
        raise CheckpointError(f"{path}: not a sphsolid checkpoint (no {missing[0]!r}); run "
                              f"without --resume and with --overwrite to start over")
    digest = arrays.pop("digest").tobytes().decode("ascii", "replace")
    if _digest(arrays) != digest:
        raise CheckpointError(f"{path}: corrupt checkpoint (its SHA-256 does not match its "
                              f"contents); run without --resume and with --overwrite to "
                              f"start over")
    try:
        arrays["meta"] = json.loads(arrays["meta"].tobytes().decode())
    except ValueError as exc:
        raise CheckpointError(f"{path}: corrupt checkpoint metadata ({exc})") from None
    if arrays["meta"].get("format") != FORMAT:
        raise CheckpointError(f"{path}: checkpoint format {arrays['meta'].get('format')!r} "
                              f"is not this version's ({FORMAT})")
    return arrays


def _leaves(data, prefix=""):
    """``{dotted key: value}`` of nested JSON data (``bodies[0].velocity``)."""
    if isinstance(data, dict):
        out = {}
        for k, v in data.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(data, list) and any(isinstance(v, (dict, list)) for v in data):
        out = {}
        for i, v in enumerate(data):
            out.update(_leaves(v, f"{prefix}[{i}]"))
        return out
    return {prefix: data}


def _what_differs(saved, scene) -> str:
    """The first scene key whose value differs between the checkpoint's scene ``saved``
    and ``scene``, in words; or, where the keys agree, that the particles differ (a body's
    mesh file was edited)."""
    if saved is None:  # a checkpoint written before the scene was kept in it
        return "other keys or --set values, or an edited mesh"
    old, new = _leaves(saved), _leaves(fingerprinted_scene(scene))
    for key in list(new) + [k for k in old if k not in new]:
        if key not in old:
            return f"{key} is {new[key]!r} here and unset in the checkpoint"
        if key not in new:
            return f"{key} is {old[key]!r} in the checkpoint and unset here"
        if old[key] != new[key]:
            return f"{key} is {new[key]!r} here, {old[key]!r} in the checkpoint"
    return "the same keys, but other particles at t = 0: a body's mesh file was edited"


def restore(sim, ck: dict, fp: str, times: list, path) -> int:
    """Put the checkpoint's evolving state into ``sim`` (freshly built from the scene).

    ``fp`` is the fingerprint of the scene ``sim`` runs, ``times`` its frame times.
    Returns the index of the checkpoint's frame. Raises CheckpointError when the
    checkpoint belongs to another scene or does not fit this frame schedule."""
    meta = ck["meta"]
    if meta["fingerprint"] != fp:
        raise CheckpointError(f"{path}: the checkpoint was made by another scene "
                              f"({_what_differs(meta.get('scene'), sim.scene)}); only "
                              f"simulation.end_time and threads may change on --resume")
    k = int(meta["frame"])
    t = float.fromhex(meta["t_hex"])
    if k >= len(times):
        raise CheckpointError(f"{path}: the checkpoint is at frame {k} (t = {t:.6g} s), past "
                              f"this scene's last frame {len(times) - 1} "
                              f"(end_time {times[-1]:.6g} s)")
    if times[k] != t:
        raise CheckpointError(f"{path}: the checkpoint's frame {k} is at t = {t:.9g} s but "
                              f"this scene's frame {k} is at {times[k]:.9g} s (the first run "
                              f"ended at an end_time that is not a whole number of frames)")
    s = sim.state
    n, nb = (int(v) for v in ck["counts"])
    if nb != s.n_boundary or n < nb or n > s.capacity:  # fewer than at t = 0: outflow
        raise CheckpointError(f"{path}: the checkpoint holds {n} particles ({nb} walls), "
                              f"which this scene cannot have")
    s.resize(n)
    for key in FIELDS:
        a = ck[f"state_{key}"]
        dst = getattr(s, key)
        if a.shape != dst.shape or a.dtype != dst.dtype:
            raise CheckpointError(f"{path}: the checkpoint's {key!r} has shape {a.shape} "
                                  f"{a.dtype}, this scene's {dst.shape} {dst.dtype}")
        dst[...] = a
    if len(meta["emitters"]) != len(sim.asm.emitters):
        raise CheckpointError(f"{path}: the checkpoint has {len(meta['emitters'])} emitters, "
                              f"this scene {len(sim.asm.emitters)}")
    for e, (_, emitted) in zip(sim.asm.emitters, meta["emitters"]):
        e.emitted = int(emitted)  # the layers count follows from it
    sim.t = t
    sim.t_next_frame = t
    sim.steps = int(meta["steps"])
    sim.dt = float.fromhex(meta["dt_hex"])
    sim.dt_limit = meta["dt_limit"]
    sim.v_max = float.fromhex(meta["v_max_hex"])
    sim.clamp_count = int(meta["clamp_count"])
    sim.open_clamp_count = int(meta.get("open_clamp_count", 0))
    sim.outflow_count = int(meta.get("outflow_count", 0))
    s.next_id = int(meta.get("next_id", n - nb))  # before outflow, the ids were 0 .. n - nb - 1
    sim.dt_stats = {"min": float.fromhex(meta["dt_min_hex"]),
                    "max": float.fromhex(meta["dt_max_hex"]),
                    "sum": float.fromhex(meta["dt_sum_hex"]),
                    "limits": dict(meta["limits"])}
    sim.cell_order_seconds = float(meta["cell_order_seconds"])
    for name, sec in meta["timers"].items():
        if name in sim.timers:
            sim.timers[name] = float(sec)
    # the earlier processes' first calls; this process's own are added as they happen
    for name, sec in meta.get("first_call_timers", {}).items():
        if name in sim.first_call_timers:
            sim.first_call_timers[name] = float(sec)
    return k
