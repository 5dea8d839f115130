"""sphsolid: unified SPH simulation of deformable solids interacting with fluids."""
__version__ = "0.1.0"
