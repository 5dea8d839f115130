"""Shapes -> particle samples on the scene's common lattice."""
from .sampling import Lattice, sample_body, sample_bodies

__all__ = ["Lattice", "sample_body", "sample_bodies"]
