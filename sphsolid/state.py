"""The unified particle state (paper §3.2, Table 1): one structure of arrays for every kind.

Attributes per particle, SI units:

==============  =========  ====================================================
``kind``        1          :class:`Kind` (fluid, solid, boundary)
``body``        1          index of the body it was sampled from (-1: wall)
``phase``       1          the paper's colour attribute C: its material's index
``mass``        kg         m_i, calibrated so a lattice at rest has rest density
``rest_density`` kg/m^3    rho0_i of its material
``volume``      m^3        V_i = m_i / rho_i (walls: Akinci boundary volume)
``x``           m          position
``v``           m/s        velocity
``force``       N          accumulated force of the current step
``density``     kg/m^3     rho_i
``pressure``    Pa         P_i
``viscosity``   Pa s       dynamic viscosity mu_i of its material
``shift_v``     m/s        transport velocity less velocity, v~ - v (Adami et al. 2013;
                           0 unless ``[physics.transport_velocity]`` is on)
``impulse``     Pa s       the DFSPH divergence-free solve's pressure impulse
                           (``physics/pressure_dfsph.py``; 0 unless it is on)
``id``          1          stable id of a moving particle: how many moving particles
                           existed before it was made (walls: -1); frames list it
==============  =========  ====================================================

Walls (kind boundary) are stored first, ``[0, n_boundary)``, and never move; the moving
particles follow, in an open container (``floor``, ``none``) the solids before the fluids
(``assemble``); particles added later (emitters, fluid) are appended at the end, so
there the storage tail is always fluid. The
simulation renumbers the fluid particles in cell order at every frame start
(:meth:`ParticleState.permute`) and removes the fluid that leaves an open domain
(:meth:`ParticleState.remove_fluid`), so a storage index is not an identity: ``id`` is.
Ids are unique and never reused; a removed particle's id is gone. Solid slots never move
(their rest configuration and held particles are storage indices). Storage
has a capacity that grows geometrically; the public attributes are views of the first
``n`` entries, so compiled passes see the same array types and never recompile.
"""
from __future__ import annotations

from enum import IntEnum

import numpy as np

from .kernels import FLOAT


class Kind(IntEnum):
    FLUID = 0
    SOLID = 1
    BOUNDARY = 2


#: name -> (dtype, trailing shape)
FIELDS = {
    "kind": (np.int8, ()),
    "body": (np.int32, ()),
    "phase": (np.int32, ()),
    "mass": (FLOAT, ()),
    "rest_density": (FLOAT, ()),
    "volume": (FLOAT, ()),
    "x": (FLOAT, (3,)),
    "v": (FLOAT, (3,)),
    "force": (FLOAT, (3,)),
    "density": (FLOAT, ()),
    "pressure": (FLOAT, ()),
    "viscosity": (FLOAT, ()),
    "shift_v": (FLOAT, (3,)),
    "impulse": (FLOAT, ()),
    "id": (np.int32, ()),
}


class ParticleState:
    """Structure of arrays for all particles; see the module docstring for the fields."""

    def __init__(self, n: int = 0, capacity: int | None = None):
        cap = max(int(capacity if capacity is not None else n), 1)
        self._buf = {k: np.zeros((cap,) + shape, dtype=dt) for k, (dt, shape) in FIELDS.items()}
        self.n = 0
        self.n_boundary = 0
        self.next_id = 0  # the id the next new moving particle gets (ids are never reused)
        self._set_views(n)

    # -- storage -----------------------------------------------------------------------
    @property
    def capacity(self) -> int:
        return self._buf["x"].shape[0]

    def _set_views(self, n: int) -> None:
        self.n = n
        for k, arr in self._buf.items():
            setattr(self, k, arr[:n])

    def reserve(self, capacity: int) -> None:
        """Grow storage to at least ``capacity`` particles, keeping the contents."""
        if capacity <= self.capacity:
            return
        cap = max(capacity, int(self.capacity * 1.5) + 1)
        for k, arr in self._buf.items():
            new = np.zeros((cap,) + arr.shape[1:], dtype=arr.dtype)
            new[: self.n] = arr[: self.n]
            self._buf[k] = new
        self._set_views(self.n)

    def resize(self, n: int) -> None:
        """Make the first ``n`` entries the particles (a checkpoint restores its count)."""
        self.reserve(n)
        self._set_views(n)

    def append(self, **fields) -> slice:
        """Append particles; every field not given is zero. Returns the new index range."""
        m = len(next(iter(fields.values())))
        start = self.n
        self.reserve(start + m)
        self._set_views(start + m)
        for k, val in fields.items():
            if k not in FIELDS:
                raise KeyError(f"unknown particle field {k!r}")
            getattr(self, k)[start:] = val
        return slice(start, start + m)

    def permute(self, slots: np.ndarray, source: np.ndarray) -> None:
        """Move the particle at ``source[k]`` into slot ``slots[k]``, every field, where
        ``source`` is a permutation of ``slots``."""
        for k in FIELDS:
            a = getattr(self, k)
            a[slots] = a[source]

    def remove_fluid(self, slots: np.ndarray) -> None:
        """Remove the fluid particles at storage ``slots`` (distinct), keeping the order of
        the other fluid particles and every solid and wall in its slot: the fluid slots
        from the first removed one on are compacted (a stable shift down) and ``n``
        shrinks. Needs the last ``len(slots)`` slots of storage to be fluid, which the
        solids-first order of ``assemble`` in an open container guarantees."""
        slots = np.unique(np.asarray(slots, dtype=np.int64))
        r = len(slots)
        if r == 0:
            return
        if slots[0] < self.n_boundary or np.any(self.kind[slots] != 0):
            raise ValueError("only fluid particles can be removed")
        if np.any(self.kind[self.n - r:] != 0):
            raise ValueError("a solid or wall lies in the storage tail; fluid cannot be "
                             "removed without moving it")
        first = int(slots[0])
        fluid = first + np.flatnonzero(self.kind[first:] == 0)  # includes every slot
        keep = fluid[~np.isin(fluid, slots, assume_unique=True)]
        dest = fluid[:len(keep)]
        for k in FIELDS:
            a = getattr(self, k)
            a[dest] = a[keep]  # the right side is a copy: an overlapping shift is safe
        self._set_views(self.n - r)

    def id_order(self) -> np.ndarray:
        """Storage positions, among the moving particles, in increasing id: ``a[moving]
        [id_order()]`` lists a field by id. Ids are unique but not contiguous once
        particles have left (outflow): the k-th entry is the k-th smallest id present."""
        return np.argsort(self.id[self.moving], kind="stable")

    def next_ids(self, m: int) -> np.ndarray:
        """Ids for ``m`` new moving particles: the next ``m`` never given (a removed
        particle's id is not reused)."""
        first = self.next_id
        self.next_id += m
        return np.arange(first, first + m, dtype=np.int32)

    @property
    def moving(self) -> slice:
        """Index range of the particles that move (fluid and solid)."""
        return slice(self.n_boundary, self.n)
