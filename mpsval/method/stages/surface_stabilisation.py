"""What fills the void beside the free surface: nothing, the atmosphere at p = 0 in the pressure
gradient (space potential, after Tsuruta et al. 2015), or virtual particles at p = 0 around the
surface rows, which become PPE unknowns (after Shibata et al. 2015). The forms are derived in
``mps_free_surface_stabilisation`` and ``mps_virtual_surface``; docs/methods.md gives the derivation's
steps and caveats.
"""

from __future__ import annotations

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import KIND_FLUID, ROLE_DIRICHLET, ROLE_UNKNOWN
from mpsval.method import ppe
from mpsval.method.stages.base import Concern
from mpsval.method.stages.laplacian import PPELaplacian
from mpsval.method.stages.ppe_source import PPESource
from mpsval.method.stages.pressure_gradient import PressureGradient


class SurfaceStabilisation(Concern):
    """The free-surface stabilisation; the base class's methods are those of an empty void (the
    variants override what they fill)."""

    option = "free_surface_stabilisation"
    default = "none"
    doc = "what fills the void beside the free surface: nothing, the space potential, or virtual particles"

    def surface_rows(self, role: np.ndarray, kind: np.ndarray) -> np.ndarray:
        """The free-surface particles that become PPE unknowns (none but with virtual particles)."""
        return np.zeros(role.shape, dtype=bool)

    def virtual_density(self, surface: np.ndarray, number_density: np.ndarray) -> np.ndarray:
        """V_i, the number density of the virtual particles that complete ``number_density`` at the
        rows ``surface``: V_flat, but no more than the deficit n0 - n*_i (0 elsewhere)."""
        lattice = self.lattice
        return fk.virtual_number_density(surface.astype(np.int64), number_density, lattice.n0_n,
                                         lattice.void_density_flat)

    def add_virtual_source(self, total, surface, number_density, dt: float, source: PPESource) -> None:
        """What the density-error terms of the source gain at the surface rows, in place."""
        return None

    def complete_matrix(self, matrix, role, pos, surface, nbrs: fk.Neighbours, laplacian: PPELaplacian) -> None:
        """The virtual particles of the surface rows in the PPE matrix, in place."""
        return None

    def add_gradient_term(self, gradient, pos, p, role, nbrs: fk.Neighbours, form: PressureGradient) -> None:
        """The term of the void beside the free surface in the pressure gradient, in place."""
        return None


class NoStabilisation(SurfaceStabilisation, value="none"):
    """Nothing fills the void."""


class SpacePotential(SurfaceStabilisation, value="space-potential"):
    """The void in the support of the free-surface particles and of the unknowns with one within re_n
    is filled with the atmosphere at p_s = 0 for the gradient: the gradient gets
    (D/n0) f(p_i, p_s) (-d_i), d_i = sum over the present j of w_ij r_ij/r_ij^2."""

    def add_gradient_term(self, gradient, pos, p, role, nbrs, form):
        lattice = self.lattice
        receives = fk.space_potential_receivers(pos, role, nbrs, lattice.re_n)
        gradient += fk.space_potential_gradient(pos, p, receives, nbrs, lattice.re_n, lattice.n0_n, form.value, p_s=0.0)


class VirtualParticles(SpacePotential, value="virtual-particles"):
    """The fluid particles that the free-surface criterion flags become PPE unknowns ("surface rows"),
    and the void of their support holds virtual particles at p = 0 on the reference lattice: in the
    matrix diagonal (-c W_void,i), in the density-error source (n*_i + V_i) and, through the space
    potential's term, in the gradient. Wall particles keep p = 0."""

    def surface_rows(self, role, kind):
        return (role == ROLE_DIRICHLET) & (kind == KIND_FLUID)

    def add_virtual_source(self, total, surface, number_density, dt, source):
        """The density-error terms with n*_i + V_i in place of n*_i (PPESource.virtual_density_gain)."""
        if surface.any():
            total += source.virtual_density_gain(number_density, self.virtual_density(surface, number_density), dt)

    def complete_matrix(self, matrix, role, pos, surface, nbrs, laplacian):
        if surface.any():
            void = laplacian.void_weight(pos, surface, nbrs)
            ppe.add_to_diagonal(matrix, -laplacian.coefficient * void[role == ROLE_UNKNOWN])
