"""The neighbour lists of a step: every particle's neighbours within the support radius H,
from the cell list of ``neighbors/cell_list.py`` (a Verlet superset with a skin, patched
where few particles moved; see there).

Not a physics model of its own: the pair effects (density, pressure, viscosity, surface
tension, particle shifting) read the lists from the step context, so the pass is built
only when one of them requires it. Elasticity alone works on its rest neighbours and
needs no search.
"""
from __future__ import annotations

from .effect import Effect, Pass


class Neighbors(Pass):
    """Builds the CSR neighbour lists ``start``/``index`` and the rows per thread."""

    name = "neighbors"

    def run(self, ctx):
        ctx.start, ctx.index = ctx.cells.build(ctx.state.x, ctx.state.n_boundary)
        ctx.blocks = ctx.cells.blocks  # the rows per thread, for the pair loops


EFFECT = Effect(
    "neighbors", passes={"neighbors": "neighbors"}, on_demand=True,
    build=lambda scene, asm, earlier: [Neighbors()],
    reads=("x",), context_writes=("start", "index", "blocks"),
    doc="the neighbour lists, for the effects that require them")
