"""The pressure of the wall and dummy particles: unknowns of the PPE as in the paper's codes, or the
Neumann condition dp/dn = rho g.n with the solids out of the PPE.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import KIND_FLUID, ROLE_EXCLUDED
from mpsval.method.stages.base import Concern
from mpsval.method.stages.laplacian import PPELaplacian

if TYPE_CHECKING:
    from mpsval.method.neighbours import NeighbourLists

#: g at time t for every particle, (n, dim), or the case's g where no wall moves
GravityAt = Callable[[float], np.ndarray]


class Walls(Concern):
    """How the solids get their pressure."""

    option = "wall_pressure"
    default = "ppe"
    doc = "the pressure of the solids: PPE unknowns (walls) and no pressure (dummies), or a Neumann condition"

    def exclude_solids(self, role: np.ndarray, kind: np.ndarray) -> None:
        """The roles of the solids, in place, after the free-surface criterion."""
        raise NotImplementedError

    def add_known_term(self, rhs, unknown, pos, nbrs: fk.Neighbours, kind, laplacian: PPELaplacian,
                       gravity_at: GravityAt, t: float) -> None:
        """The known wall part of the unknowns' rows, moved to ``rhs`` in place."""
        raise NotImplementedError

    def complete_pressure(self, pos, p, kind, nbrs: fk.Neighbours, gravity_at: GravityAt, t: float,
                          clip: Callable[[np.ndarray], None]) -> np.ndarray:
        """The pressure of every particle after the solve."""
        raise NotImplementedError

    def gradient_support(self, pos, p, role, lists: NeighbourLists, n_pressure: int) -> tuple:
        """(positions, pressures, list, roles) over which the pressure gradient is summed."""
        raise NotImplementedError


class PPEWalls(Walls, value="ppe"):
    """Wall particles are PPE unknowns and dummy particles take no part in the gradient (the paper's
    codes)."""

    def exclude_solids(self, role, kind):
        return None

    def add_known_term(self, rhs, unknown, pos, nbrs, kind, laplacian, gravity_at, t):
        return None

    def complete_pressure(self, pos, p, kind, nbrs, gravity_at, t, clip):
        return p

    def gradient_support(self, pos, p, role, lists, n_pressure):
        return pos[:n_pressure], p[:n_pressure], lists.pressure, role[:n_pressure]


class NeumannWalls(Walls, value="neumann"):
    """Walls and dummies leave the PPE; each solid neighbour j of a fluid row contributes the known
    difference p_j - p_i = rho g.(r_j - r_i) (g - a_j at a wall accelerating with a_j), and after the
    solve every solid gets the w-weighted hydrostatic extrapolation of its fluid neighbours'
    pressure within re_lap and joins the gradient."""

    def exclude_solids(self, role, kind):
        role[kind != KIND_FLUID] = ROLE_EXCLUDED

    def add_known_term(self, rhs, unknown, pos, nbrs, kind, laplacian, gravity_at, t):
        rhs -= laplacian.wall_term(pos, kind, gravity_at(t), self.fluid.rho, nbrs)[unknown]

    def complete_pressure(self, pos, p, kind, nbrs, gravity_at, t, clip):
        p = fk.solid_pressure(pos, p, kind, gravity_at(t), self.fluid.rho, nbrs, self.lattice.re_lap)
        clip(p)
        return p

    def gradient_support(self, pos, p, role, lists, n_pressure):
        return pos, p, lists.near, role
