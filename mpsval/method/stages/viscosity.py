"""The viscous term of the prediction step (Eq. 20): nu times the Eq. 6 Laplacian of the velocity, or
the strain-based viscosity of Eqs. 15-18.
"""

from __future__ import annotations

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.method.stages.base import Concern


class Viscosity(Concern):
    """The viscous acceleration of every particle over the Laplacian's list (re_lap)."""

    option = "viscosity"
    default = "laplacian"
    doc = "the viscous term of the prediction: nu times Eq. 6, or the strain-based viscosity (Eqs. 15-18)"

    def term(self, pos, vel, nbrs: fk.Neighbours) -> np.ndarray:
        raise NotImplementedError


class LaplacianViscosity(Viscosity, value="laplacian"):
    """nu times Eq. 6 on the velocity."""

    def term(self, pos, vel, nbrs):
        lattice = self.lattice
        return self.fluid.nu * fk.laplacian(pos, vel, nbrs, lattice.re_lap, lattice.n0_lap, lattice.lam)


class PrintedStrainBasedViscosity(Viscosity, value="sbv"):
    """Eqs. 15-18 as printed: Eq. 18 gives the viscous term the wrong sign (an anti-diffusion)."""

    def term(self, pos, vel, nbrs):
        lattice = self.lattice
        return fk.viscous_sbv(pos, vel, nbrs, lattice.re_lap, lattice.n0_lap, self.fluid.nu)


class NormalisedStrainBasedViscosity(Viscosity, value="sbv-normalised"):
    """Eqs. 15-18 with the true sign of grad w and the lattice normalisation."""

    def term(self, pos, vel, nbrs):
        lattice = self.lattice
        return fk.viscous_sbv_normalised(pos, vel, nbrs, lattice.re_lap, lattice.inverse_distance_sum_lap, self.fluid.nu)
