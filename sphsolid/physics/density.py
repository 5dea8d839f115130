"""Particle density, selectable by name (paper §3.1 Eq. (1) and §3.2 Eq. (5)).

* ``number_density`` — the paper's Eq. (5), after Solenthaler & Pajarola 2008, "Density
  contrast SPH interfaces", SCA 2008 (and Ott & Schnetter 2003): ``rho_i = m_i sum_j W_ij``.
  Each particle treats its neighbours as if they had its own mass, so a 1:10 interface
  is not smeared: a water particle next to the duck keeps ~1000 kg/m^3.
* ``standard`` — Eq. (1) applied to density: ``rho_i = sum_j m_j W_ij``, for comparison.

Walls (Akinci et al. 2012) add ``rho0_i sum_b V_b W_ib`` in both models
(docs/physics.md (Kernel and density)): a wall particle weighs as much as the fluid it
stands in for. The sums include the particle itself (W(0)). The current volume is
``V_i = m_i / rho_i`` (Eq. (5): ``1/delta_i``).

With ``[physics.delta_sph]`` the density is not summed but integrated in time by the
continuity form of the same model (``density_delta_sph``), after each step's integration.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import NO_PERIOD, PAIR_FASTMATH, minimum_image, w
from ..neighbors.cell_list import row_blocks
from . import density_delta_sph as delta_sph
from .effect import Effect, Pass

NUMBER_DENSITY = 0
STANDARD = 1
DENSITY_MODELS = {"number_density": NUMBER_DENSITY, "standard": STANDARD}


def compute_density(model, kid, H, nb, x, mass, rest_density, volume, start, index, density,
                    blocks=None, box=NO_PERIOD):
    """Density of every moving particle ``i >= nb``; updates ``volume[i] = m_i / rho_i``.
    ``blocks``: the rows per thread (``neighbors.row_blocks(start)``, made here if not
    given); the results do not depend on them. ``box``: the domain's periods
    (``kernels.period_box``; default: no axis wraps)."""
    if blocks is None:
        blocks = row_blocks(start)
    _density_rows(model, kid, H, nb, x, mass, rest_density, volume, start, index, blocks,
                  density, box)


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def _density_rows(model, kid, H, nb, x, mass, rest_density, volume, start, index, blocks,
                  density, box):
    standard = model != NUMBER_DENSITY
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            i = nb + q
            s_dyn = 0.0
            s_wall = 0.0
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])  # unsigned: see kernels.py
                ex = xi - x[j, 0]
                ey = yi - x[j, 1]
                ez = zi - x[j, 2]
                ex, ey, ez = minimum_image(ex, ey, ez, box)
                wij = w(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
                # selects on loads made for every pair, not branches: the loop then vectorizes
                # (SIMD gathers, kernels.PAIR_FASTMATH); every j is a valid index
                wall = j < nb
                vj = volume[j]
                mj = mass[j]
                s_wall += vj * wij if wall else 0.0
                dyn = mj * wij if standard else wij
                s_dyn += 0.0 if wall else dyn
            if model == NUMBER_DENSITY:
                rho = mass[i] * s_dyn + rest_density[i] * s_wall  # Eq. (5) + walls
            else:
                rho = s_dyn + rest_density[i] * s_wall  # Eq. (1) + walls
            density[i] = rho
            volume[i] = mass[i] / rho


class Density(Pass):
    name = "density"

    def __init__(self, model: str):
        self.model = DENSITY_MODELS[model]

    def run(self, ctx):
        s = ctx.state
        compute_density(self.model, ctx.kernels.value, ctx.H, s.n_boundary, s.x, s.mass,
                        s.rest_density, s.volume, ctx.start, ctx.index, s.density,
                        ctx.blocks, ctx.box)


def build(scene, asm, earlier):
    """The summed density of Eq. (5) (or Eq. (1)); with ``[physics.delta_sph]`` its
    continuity form integrated after each step instead (``density_delta_sph``)."""
    if scene.physics.delta_sph is not None:
        return [delta_sph.build(scene, asm)]
    return [Density(scene.simulation.density_model)]


EFFECT = Effect(
    "density", passes={"density": "density", "continuity_density": "after_integrate"},
    on_demand=True, requires=("neighbors",), build=build,
    reads=("x", "v", "mass", "rest_density", "density", "volume", "kind"),
    writes=("density", "volume"), context_reads=("start", "index", "blocks", "dt", "t"),
    doc="density and volume of the current positions (summed), or integrated by the "
        "continuity equation with delta-SPH diffusion, for the effects that require them")
