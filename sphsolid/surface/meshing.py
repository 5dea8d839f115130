"""Per-frame surfaces of a run's output folder: ``OUT/meshes/<name>_NNNNN.{ply,obj,inc}``.

A *phase* is one surface per frame:

* a **fluid**: every fluid particle of one material, from bodies and emitters alike
  (a body index ``b < len(bodies)`` is a body, ``len(bodies) + k`` is emitter k); its
  name is the material's name;
* a **solid**: the particles of one solid body; its name is the body's name.

Fluids are always colour-field iso-surfaces (:mod:`.field`), smoothed with feature
weights (:mod:`.smoothing`; ``Settings.smoothing`` and ``normal_smoothing`` iterations,
0 for the raw marching-cubes surface). A solid built from a mesh
file is, by default, its own source mesh carried by its particles (:mod:`.skin`,
``solids="skin"``): the crisp duck of the scene file, not a blob of 1,280 particles
whose iso-surface rounds every feature smaller than two spacings. ``solids="field"`` gives
the iso-surface for every solid instead; box, sphere and ellipsoid solids always use it.

Particle volumes are ``V_j = m_j / rho_j`` with the run's masses (``m = rho0 /
lattice_sum``, ``sphsolid/assemble.py``) and the frame's densities (the rest density
where a density is missing or not positive). The rest positions of a skinned solid are
its particles' positions in frame 0, matched by the stable particle ``id``.

``OUT/meshes/frame_NNNNN.json`` is written last for each frame: the settings and the
meshes (name, kind, method, vertex and face counts). A frame whose record holds the same
settings is skipped unless forced, so an interrupted job resumes where it stopped.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import layout
from ..io.files import atomic_write_json
from . import DEFAULT_NORMAL_SMOOTHING, DEFAULT_SMOOTHING
from .field import DEFAULT_GRID, DEFAULT_ISO, SurfaceMesh, iso_surface
from .smoothing import smooth_surface, wall_contact
from .skin import DEFAULT_SUPPORT, Skin
from .writers import pov_identifier, write_obj, write_ply, write_pov_inc

SOLID_METHODS = ("skin", "field")


@dataclass(frozen=True)
class Settings:
    iso: float = DEFAULT_ISO       # fraction of the interior colour value
    grid: float = DEFAULT_GRID     # grid spacing in units of d
    solids: str = "skin"           # "skin" | "field": surface of mesh-built solids
    smoothing: int = DEFAULT_SMOOTHING                # Laplacian iterations (.smoothing)
    normal_smoothing: int = DEFAULT_NORMAL_SMOOTHING  # normal iterations (.smoothing)

    def as_dict(self) -> dict:
        return {"iso": self.iso, "grid": self.grid, "solids": self.solids,
                "smoothing": self.smoothing, "normal_smoothing": self.normal_smoothing,
                "kernel": "cubic", "version": 4}  # 4: volume restoration bounded to d/2 per round


@dataclass
class Phase:
    name: str                 # file stem, [A-Za-z0-9_-]
    kind: str                 # "fluid" | "solid"
    material: str
    bodies: tuple             # body indices in the frame's `body` field
    mesh: object = None       # solid built from a mesh: the scene's Body


def _safe(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_")
    return s or "body"


class RunOutput:
    """A run's output folder: its scene, frames, phases and particle masses."""

    def __init__(self, out):
        from ..kernels import KERNEL_SETS, lattice_sum
        from ..scene import SceneError, load_scene

        self.out = Path(out)
        scene_file = self.out / layout.SCENE
        if not scene_file.is_file():
            raise InputError(f"{self.out} holds no run: {scene_file} is missing "
                             f"(write one with `sphsolid run SCENE --out {self.out}`)")
        try:
            self.scene = load_scene(scene_file)
        except SceneError as exc:
            raise InputError(str(exc)) from None
        self.frames = {}
        pdir = self.out / layout.PARTICLES
        if pdir.is_dir():
            for p in pdir.iterdir():
                m = layout.FRAME_RE.match(p.name)
                if m:
                    self.frames[int(m.group(1))] = p
        if not self.frames:
            raise InputError(f"{self.out} holds no frames: {pdir}/frame_NNNNN.vtu is missing")
        sim = self.scene.simulation
        self.d = sim.particle_spacing
        self.H = sim.support_ratio * self.d
        delta0 = lattice_sum(KERNEL_SETS[sim.kernel].value, self.d, self.H)
        mats = {m.name: m for m in self.scene.materials}
        owners = [(b.material, b) for b in self.scene.bodies] + \
                 [(e.material, None) for e in self.scene.emitters]
        self.rest_density = np.array([mats[m].density for m, _ in owners])
        self.mass = self.rest_density / delta0
        self.phases = self._phases(mats, owners)
        from ..assemble import walled_faces

        self.walled = walled_faces(self.scene.container)

    def _phases(self, mats, owners) -> list[Phase]:
        phases: list[Phase] = []
        fluids: dict[str, list[int]] = {}
        for i, (mat, _) in enumerate(owners):
            if mats[mat].kind == "fluid":
                fluids.setdefault(mat, []).append(i)
        for mat, idx in fluids.items():
            phases.append(Phase(_safe(mat), "fluid", mat, tuple(idx)))
        for i, b in enumerate(self.scene.bodies):
            if mats[b.material].kind == "solid":
                phases.append(Phase(_safe(b.name), "solid", b.material, (i,),
                                    b if b.shape == "mesh" else None))
        # unique file names and POV-Ray identifiers (a fluid material named like a solid
        # body; "a-b" and "a_b" share an identifier; "Duck" and "duck" a file on a
        # case-blind file system): each name is checked against every name already taken,
        # suffixes included, so that a renamed "water" does not become "water_2" beside a
        # body already named "water_2" and write the same files
        taken: set[str] = set()
        for p in phases:
            name, n = p.name, 1
            while pov_identifier(name).lower() in taken:
                n += 1
                name = f"{p.name}_{n}"
            taken.add(pov_identifier(name).lower())
            p.name = name
        return phases

    def select(self, spec: str | None) -> list[int]:
        """Frame indices for ``--frames``: ``A:B`` (A..B-1, either end optional), ``K``."""
        ks = sorted(self.frames)
        if not spec:
            return ks
        try:
            if ":" in spec:
                a, b = spec.split(":", 1)
                lo = int(a) if a.strip() else ks[0]
                hi = int(b) if b.strip() else ks[-1] + 1
            else:
                lo = int(spec)
                hi = lo + 1
        except ValueError:
            raise InputError(f"--frames {spec!r}: expected A:B, A:, :B or K "
                             f"(frame numbers)") from None
        chosen = [k for k in ks if lo <= k < hi]
        if not chosen:
            raise InputError(f"--frames {spec}: no frame in that range "
                             f"(the run has frames {ks[0]}..{ks[-1]})")
        return chosen

    def read_frame(self, k: int) -> dict:
        """Frame k's particles; a file that is not a readable frame (truncated, empty, not
        VTU, a field missing) is an :class:`InputError` naming it. ``meshio.read`` ends
        the process on some such files (``sys.exit(1)``, which takes a pool worker down
        with it), so the VTU reader is called directly."""
        from ..io.frames import read_vtu

        path = self.frames[k]
        try:
            points, pd = read_vtu(path)
            frame = {"x": np.asarray(points, dtype=np.float64).reshape(-1, 3),
                     "kind": np.asarray(pd["kind"]).astype(np.int64),
                     "body": np.asarray(pd["body"]).astype(np.int64),
                     "density": np.asarray(pd["density"], dtype=np.float64),
                     "id": np.asarray(pd["id"]).astype(np.int64)}
            n = frame["x"].shape[0]
            if frame["x"].shape != (n, 3) or any(frame[f].shape != (n,) for f in
                                                 ("kind", "body", "density", "id")):
                raise ValueError("its fields do not have one value per particle")
            if n and (frame["body"].min() < 0 or frame["body"].max() >= len(self.mass)):
                raise ValueError("a body index is not one of the scene's")
        except Exception as exc:  # noqa: BLE001 - every reader failure is the file's fault
            what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            if isinstance(exc, KeyError):
                what = f"the field {exc} is missing"
            raise InputError(f"{path}: frame {k} is not a readable particle frame ({what}); "
                             f"run the scene again to write it (sphsolid run ... --overwrite)"
                             ) from None
        return frame

    def volumes(self, frame: dict, rows: np.ndarray) -> np.ndarray:
        b = frame["body"][rows]
        rho = frame["density"][rows]
        rho0 = self.rest_density[b]
        rho = np.where(np.isfinite(rho) & (rho > 0), rho, rho0)
        return self.mass[b] / rho

    def walls(self):
        """The wall particles (``OUT/walls.vtu``): positions (N, 3) [m] and Akinci volumes
        [m^3]; none for a run without walls or without the file."""
        if not hasattr(self, "_walls"):
            import meshio

            self._walls = (np.zeros((0, 3)), np.zeros(0))
            path = self.out / layout.WALLS
            if path.is_file():
                try:
                    m = meshio.vtu.read(path)
                    self._walls = (np.asarray(m.points, dtype=np.float64),
                                   np.asarray(m.point_data["volume"], dtype=np.float64))
                except Exception as exc:  # noqa: BLE001 - any reader failure: the file's
                    raise InputError(f"{path}: not a readable wall file "
                                     f"({type(exc).__name__}: {exc})") from None
        return self._walls

    def mesh_dir(self) -> Path:
        return self.out / layout.MESHES

    def record_path(self, k: int) -> Path:
        return layout.mesh_record_path(self.out, k)

    def mesh_path(self, name: str, k: int, ext: str) -> Path:
        return layout.mesh_path(self.out, name, k, ext)


# Per-process caches (a worker meshes many frames of one run).
_RUNS: dict = {}
_SKINS: dict = {}
_DIGESTS: dict = {}  # (mesh file, size, mtime_ns) -> SHA-256


def open_run(out) -> RunOutput:
    key = str(Path(out).resolve())
    if key not in _RUNS:
        _RUNS[key] = RunOutput(out)
    return _RUNS[key]


def _check_mesh_file(run: RunOutput, body) -> None:
    """The body's mesh file must be the one the run sampled (``run.json``'s
    ``mesh_files``; a run without that record is not checked), so that an edited file
    is not skinned onto the run's particles (a duck scaled by 2 after the run would come
    out twice the size)."""
    from ..geometry.mesh import file_sha256

    try:
        rec = json.loads((run.out / layout.RUN_RECORD).read_text(encoding="utf-8"))
        want = rec.get("mesh_files", {}).get(body.name, {}).get("sha256")
    except (OSError, ValueError, AttributeError):
        return
    if not want:
        return
    try:
        st = Path(body.file).stat()
        key = (str(body.file), st.st_size, st.st_mtime_ns)
        if key not in _DIGESTS:  # hashed once per file version, not once per frame
            _DIGESTS[key] = file_sha256(body.file)
        have = _DIGESTS[key]
    except OSError:
        return  # missing or unreadable: load_closed_mesh says so, with the same hint
    if have != want:
        raise InputError(f"solid {body.name!r}: {body.file} has changed since the run sampled "
                         f"it (its SHA-256 differs from run.json's); restore it, or pass "
                         f"--solids field to mesh the solid from its particles")


def _skin(run: RunOutput, phase: Phase) -> tuple:
    """(Skin, rest ids) of a mesh-built solid, from frame 0 and the scene's mesh file."""
    from ..geometry.mesh import MeshError, load_closed_mesh

    _check_mesh_file(run, phase.mesh)  # every frame: the cache below outlives a command
    key = (str(run.out.resolve()), phase.name)
    if key not in _SKINS:
        b = phase.mesh
        try:
            v, f = load_closed_mesh(b.file, b.scale, b.translate)
        except MeshError as exc:
            raise InputError(f"solid {phase.name!r}: {exc}; pass --solids field to mesh it "
                             f"from its particles instead") from None
        if 0 not in run.frames:
            raise InputError(f"solid {phase.name!r}: frame 0 (the rest positions) is missing; "
                             f"pass --solids field")
        f0 = run.read_frame(0)
        rows = np.nonzero((f0["kind"] == 1) & (f0["body"] == phase.bodies[0]))[0]
        _SKINS[key] = (Skin(v, f, f0["x"][rows], run.d, DEFAULT_SUPPORT), f0["id"][rows])
    return _SKINS[key]


def phase_meshes(run: RunOutput, frame: dict, settings: Settings):
    """[(phase, method, SurfaceMesh)] for every phase with particles in the frame."""
    out = []
    for ph in run.phases:
        kind = 0 if ph.kind == "fluid" else 1
        rows = np.nonzero((frame["kind"] == kind) & np.isin(frame["body"], ph.bodies))[0]
        if len(rows) == 0:
            continue
        if ph.kind == "solid" and ph.mesh is not None and settings.solids == "skin":
            skin, ids = _skin(run, ph)
            pos = np.full((int(max(frame["id"].max(), ids.max())) + 1, 3), np.nan)
            pos[frame["id"]] = frame["x"]
            current = pos[ids]
            if np.isnan(current).any():
                raise InputError(f"frame lacks particles of solid {ph.name!r} present in "
                                 f"frame 0; pass --solids field")
            out.append((ph, "skin", skin.mesh(current)))
        else:
            mesh = field_surface(run, frame, rows, settings)
            if not mesh.empty:
                out.append((ph, "field", mesh))
    return out


def field_surface(run: RunOutput, frame: dict, rows: np.ndarray, settings: Settings):
    """The colour-field surface of the particles ``rows`` of the frame: it meets the
    surfaces of everything else (other phases, walls) where they touch, and is smoothed
    with its wall contacts moved onto the walls and pinned."""
    rest = np.ones(len(frame["x"]), dtype=bool)
    rest[rows] = False
    wx, wv = run.walls()
    others = (np.concatenate([frame["x"][rest], wx]),
              np.concatenate([run.volumes(frame, np.nonzero(rest)[0]), wv]))
    x, vol = frame["x"][rows], run.volumes(frame, rows)
    mesh = iso_surface(x, vol, run.H, settings.grid * run.d, settings.iso, others=others)
    if settings.smoothing <= 0 or mesh.empty:
        return smooth_surface(mesh, x, vol, run.H, run.d, 0, settings.normal_smoothing)
    c = run.scene.container
    v, pinned = wall_contact(mesh.vertices, c.lower, c.upper, run.walled, run.d)
    mesh = SurfaceMesh(v, mesh.faces, mesh.normals)
    return smooth_surface(mesh, x, vol, run.H, run.d, settings.smoothing,
                          settings.normal_smoothing, pinned)


def frame_record(run: RunOutput, k: int):
    try:
        return json.loads(run.record_path(k).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def source_stamp(run: RunOutput, k: int) -> dict:
    """What the meshes of frame k were made from: the particle file's name, size and
    modification time. A run written again (``sphsolid run --overwrite``, or a frame
    replaced by hand) changes it, so its frames are meshed again and rendered again (a
    picture is current only for the mesh record it was made from), not kept as 'already
    meshed'."""
    st = Path(run.frames[k]).stat()
    return {"file": Path(run.frames[k]).name, "bytes": st.st_size, "mtime_ns": st.st_mtime_ns}


def frame_is_meshed(run: RunOutput, k: int, settings: Settings | None) -> bool:
    """The frame has a complete record of the current particle file (with these settings,
    unless ``settings`` is None)."""
    rec = frame_record(run, k)
    if rec is None or (settings is not None and rec.get("settings") != settings.as_dict()):
        return False
    if rec.get("source") != source_stamp(run, k):
        return False
    return all(run.mesh_path(m["name"], k, ext).is_file()
               for m in rec.get("meshes", ()) for ext in layout.MESH_EXTS)


def mesh_frame(out, k: int, settings: Settings, force: bool = False,
               any_settings: bool = False) -> dict:
    """Mesh frame k of the run in ``out``; returns ``{"frame", "skipped", "meshes"}``.

    Skipped when already meshed with ``settings`` (with any settings if ``any_settings``),
    unless ``force``."""
    run = open_run(out)
    if not force and frame_is_meshed(run, k, None if any_settings else settings):
        rec = frame_record(run, k)
        return {"frame": k, "skipped": True, "meshes": rec["meshes"]}
    frame = run.read_frame(k)
    # the record goes first and comes back last: a meshing stopped between its files
    # leaves the frame unmeshed, not recorded as meshed with a mix of old and new files
    run.record_path(k).unlink(missing_ok=True)
    meshes = []
    for ph, method, mesh in phase_meshes(run, frame, settings):
        note = f"frame {k}, {ph.kind} {ph.name!r}, {method}"
        write_ply(run.mesh_path(ph.name, k, "ply"), mesh, note)
        write_obj(run.mesh_path(ph.name, k, "obj"), mesh, note)
        ident = pov_identifier(ph.name)
        write_pov_inc(run.mesh_path(ph.name, k, "inc"), mesh, ident, note)
        meshes.append({"name": ph.name, "kind": ph.kind, "material": ph.material,
                       "method": method, "pov": ident, "vertices": len(mesh.vertices),
                       "faces": len(mesh.faces)})
    present = {m["name"] for m in meshes}
    for ph in run.phases:  # files a previous meshing of this frame left for a phase now empty
        if ph.name not in present:
            for ext in layout.MESH_EXTS:
                run.mesh_path(ph.name, k, ext).unlink(missing_ok=True)
    atomic_write_json(run.record_path(k), {"frame": k, "settings": settings.as_dict(),
                                           "source": source_stamp(run, k), "meshes": meshes})
    return {"frame": k, "skipped": False, "meshes": meshes}
