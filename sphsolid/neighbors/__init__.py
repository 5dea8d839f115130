"""Neighbour search: a cell-linked list (production) and brute force (the test oracle).

Both return the same CSR structure for query particles ``i in [first, n)``: the neighbours
of particle ``i`` are ``index[start[i - first]:start[i - first + 1]]``, every particle ``j`` in
``[0, n)`` with ``|x_i - x_j| < H``, the particle itself included (density sums need W(0)).
Brute force lists them in ascending index order; the cell list in the deterministic order
of its stencil scan (``cell_list``'s docstring says why and what that order depends on).
In a domain that wraps around (``periodic``), the pairs are those of the nearest images.
"""
from .cell_list import CellList
from .brute_force import brute_force_neighbors
from .periodic import PeriodicCellList

__all__ = ["CellList", "PeriodicCellList", "brute_force_neighbors"]
