"""Clamped supports: the particles of a body's hold region (``bodies[k].hold_lower`` /
``hold_upper``) go back to their rest positions, at rest, after every step, so that the
body is clamped there (the cantilever of ``scenes/elastic_plate.toml``)."""
from __future__ import annotations

import numpy as np

from .effect import Effect, Pass


class Hold(Pass):
    """Clamped supports: held solid particles go back to rest after each step."""

    name = "hold"

    def __init__(self, held, x_rest):
        self.held = np.asarray(held, dtype=np.int64)
        self.x_rest = np.asarray(x_rest, dtype=np.float64).copy()

    def run(self, ctx):
        s = ctx.state
        s.x[self.held] = self.x_rest
        s.v[self.held] = 0.0


EFFECT = Effect(
    "hold", passes={"hold": "after_integrate"},
    when=lambda scene, asm: asm.held is not None and len(asm.held) > 0,
    build=lambda scene, asm, earlier: [Hold(asm.held, asm.state.x[asm.held])],
    writes=("x", "v"), doc="clamped supports: held particles stay at rest")
