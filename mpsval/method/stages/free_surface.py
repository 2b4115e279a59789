"""Which particles are free surface: the PPE role of every particle (Dirichlet p = 0 at the surface).

Every criterion starts from n*_i < beta n0 (Koshizuka & Oka 1996, as in Gotoh & Khayyer 2008); the
variants add a second test that keeps an interior particle whose number density dips below
beta n0 (sheared or stretched, not at a surface) in the PPE.
"""

from __future__ import annotations

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.method.settings import Setting
from mpsval.method.stages.base import Concern


class FreeSurface(Concern):
    """The free-surface criterion."""

    option = "free_surface"
    default = "number-density"
    doc = "the free-surface criterion (the particles whose pressure is the Dirichlet p = 0 of the PPE)"
    settings = (Setting("beta", 0.97, "free-surface threshold: n* < beta n0 (Koshizuka & Oka 1996)", 0.5, 1.0),)

    def roles(self, pos: np.ndarray, number_density: np.ndarray, nbrs: fk.Neighbours, kind: np.ndarray) -> np.ndarray:
        """The PPE role of every particle from its predicted number density (Eq. 8 within re_n)."""
        raise NotImplementedError


class NumberDensity(FreeSurface, value="number-density"):
    """n*_i < beta n0 (Koshizuka & Oka 1996; Gotoh & Khayyer 2008)."""

    def roles(self, pos, number_density, nbrs, kind):
        return fk.ppe_roles(kind, number_density, self.lattice.n0_n, self.options.beta)


class NumberDensityAndCount(FreeSurface, value="number-density-and-count"):
    """n*_i < beta n0 and N_i < ratio N0, N_i the neighbours within re_n and N0 the lattice's
    (Tanaka & Masunaga 2010): a sheared interior particle keeps its neighbours."""

    settings = (Setting("free_surface_count_ratio", 0.85,
                        "N_i < ratio N0 (Tanaka & Masunaga 2010; N0 = 12 in 2-D at re_n = 2.1 l0, so 11 neighbours "
                        "support a particle and 10 do not)", 0.01, 1.0),)

    def roles(self, pos, number_density, nbrs, kind):
        lattice = self.lattice
        count = fk.neighbour_count(pos, nbrs, lattice.re_n)
        return fk.ppe_roles_counted(kind, number_density, lattice.n0_n, self.options.beta, count, lattice.count0_n,
                                    self.options.free_surface_count_ratio)


class NumberDensityAndAsymmetry(FreeSurface, value="number-density-and-asymmetry"):
    """n*_i < beta n0 and |F_i| > ratio |F_flat|, F_i = (1/n0) sum_j w_ij (r_j - r_i)/r_ij within re_n
    and F_flat its value on a flat lattice surface (particle distribution, after Khayyer, Gotoh &
    Shao 2009): a sheared interior particle keeps a centrally symmetric neighbourhood, F_i = 0."""

    settings = (Setting("free_surface_asymmetry_ratio", 0.5,
                        "|F_i| > ratio |F_flat|: halfway between a centrally symmetric neighbourhood (0) and a flat "
                        "surface (1)", 0.01, 1.0),)

    def roles(self, pos, number_density, nbrs, kind):
        lattice = self.lattice
        asymmetry = np.linalg.norm(fk.surface_asymmetry(pos, nbrs, lattice.re_n, lattice.n0_n), axis=1)
        return fk.ppe_roles_asymmetric(kind, number_density, lattice.n0_n, self.options.beta, asymmetry,
                                       lattice.asymmetry_flat_n, self.options.free_surface_asymmetry_ratio)
