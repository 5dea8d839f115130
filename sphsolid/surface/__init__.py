"""Surfaces and pictures of a run: ``sphsolid mesh OUT`` and ``sphsolid render OUT``.

* :mod:`.field`: colour-field iso-surfaces of particle sets (marching cubes), closed,
  outward wound, with outward vertex normals;
* :mod:`.smoothing`: feature-weighted smoothing of those surfaces and their normals;
* :mod:`.measure`: volume, pieces, sections and flatness of a mesh;
* :mod:`.skin`: a mesh-built solid's own source mesh carried by its particles;
* :mod:`.meshing`: the phases of a run (each fluid material, each solid body) and the
  per-frame files ``OUT/meshes/<name>_NNNNN.{ply,obj,inc}``;
* :mod:`.writers`: PLY, OBJ and POV-Ray ``mesh2`` files;
* :mod:`.povray`: the per-frame POV-Ray scene and the render (``OUT/render/``);
* :mod:`.jobs`: frames in parallel processes with progress and an ETA;
* :mod:`.commands`: the two subcommands behind ``sphsolid/cli.py``.

Units are SI (m). This module imports nothing heavy: ``cli.py`` reads the defaults below
to build its parser.
"""

#: default iso level of the colour field, a fraction of its interior value (see .field)
DEFAULT_ISO = 0.6
#: default marching-cubes grid spacing, in units of the particle spacing d (see .field)
DEFAULT_GRID = 0.35
#: default weighted Laplacian iterations of a fluid surface's vertices (see .smoothing)
DEFAULT_SMOOTHING = 25
#: default smoothing iterations of a fluid surface's normals (see .smoothing)
DEFAULT_NORMAL_SMOOTHING = 10
