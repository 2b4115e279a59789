"""The Laplacian of the PPE: its matrix over the unknowns, and the pair weights that the Neumann wall
term and the virtual surface particles share with it. The viscous term keeps Eq. 6 whichever this is.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from mpsval.kernels import compiled as fk
from mpsval.method.stages.base import Concern


class PPELaplacian(Concern):
    """The PPE Laplacian: c sum_j f_ij (p_j - p_i), f the pair weight and c its constant."""

    option = "laplacian"
    default = "standard"
    doc = "the Laplacian of the PPE (matrix and Neumann wall term): Eq. 6 or a higher-order one"

    #: c, the constant of the pair weights
    coefficient: float
    #: S = sum of the pair weight over the reference lattice within re_lap
    lattice_sum: float

    def matrix(self, pos, role, p_known, nbrs: fk.Neighbours) -> tuple[sp.csr_matrix, np.ndarray]:
        """The matrix over the unknowns of ``role`` and the Dirichlet part of their rows."""
        raise NotImplementedError

    def void_weight(self, pos, surface: np.ndarray, nbrs: fk.Neighbours) -> np.ndarray:
        """W_void,i = max(S - sum_j f_ij, 0) at the rows ``surface``: the pair-weight sum of the void in
        their support (every neighbour within re_lap counted)."""
        raise NotImplementedError

    def wall_term(self, pos, kind, gravity, rho: float, nbrs: fk.Neighbours) -> np.ndarray:
        """The known wall part c sum_{j solid} f_ij rho g.(r_j - r_i) of every fluid row (Neumann walls),
        with the matrix's pair weights, so that a hydrostatic field satisfies the rows exactly."""
        raise NotImplementedError


class StandardLaplacian(PPELaplacian, value="standard"):
    """Eq. 6: (2D/(lambda n0)) sum_j (p_j - p_i) w_ij."""

    def __init__(self, options, lattice, fluid):
        super().__init__(options, lattice, fluid)
        self.coefficient = 2.0 * lattice.dim / (lattice.n0_lap * lattice.lam)
        self.lattice_sum = lattice.n0_lap

    def matrix(self, pos, role, p_known, nbrs):
        lattice = self.lattice
        return fk.laplacian_matrix(pos, role, p_known, nbrs, lattice.re_lap, lattice.n0_lap, lattice.lam)

    def void_weight(self, pos, surface, nbrs):
        return fk.void_weight(pos, surface.astype(np.int64), nbrs, self.lattice.re_lap, self.lattice_sum)

    def wall_term(self, pos, kind, gravity, rho, nbrs):
        lattice = self.lattice
        return fk.neumann_wall_term(pos, kind, gravity, rho, nbrs, lattice.re_lap, lattice.n0_lap, lattice.lam)


class HigherOrderLaplacian(PPELaplacian):
    """The HL pair weights C re/r_ij^3 (Khayyer & Gotoh 2010, the divergence of the kernel gradient);
    unlike w, re/r^3 does not vanish at r = re."""

    def __init__(self, options, lattice, fluid):
        super().__init__(options, lattice, fluid)
        self.lattice_sum = lattice.hl_weight_sum_lap

    def matrix(self, pos, role, p_known, nbrs):
        return fk.laplacian_matrix_hl(pos, role, p_known, nbrs, self.lattice.re_lap, self.coefficient)

    def void_weight(self, pos, surface, nbrs):
        return fk.void_weight_hl(pos, surface.astype(np.int64), nbrs, self.lattice.re_lap, self.lattice_sum)

    def wall_term(self, pos, kind, gravity, rho, nbrs):
        return fk.neumann_wall_term_hl(pos, kind, gravity, rho, nbrs, self.lattice.re_lap, self.coefficient)


class PublishedHigherOrderLaplacian(HigherOrderLaplacian, value="hl"):
    """C = (5 - D)/n0 as published: on the lattice it overestimates the Laplacian of a quadratic by
    (5 - D) re sum 1/r / (2D n0), which tends to (5 - D)/2 as re/l0 grows."""

    def __init__(self, options, lattice, fluid):
        super().__init__(options, lattice, fluid)
        self.coefficient = fk.hl_coefficient(lattice.dim, lattice.n0_lap)


class NormalisedHigherOrderLaplacian(HigherOrderLaplacian, value="hl-normalised"):
    """C = 2D/(re sum_lattice 1/r): exact for quadratic fields on the reference lattice."""

    def __init__(self, options, lattice, fluid):
        super().__init__(options, lattice, fluid)
        self.coefficient = fk.hl_normalised_coefficient(lattice.dim, lattice.re_lap, lattice.inverse_distance_sum_lap)
