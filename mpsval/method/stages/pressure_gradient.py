"""The pressure gradient of the correction step (Eq. 21): its pair form, and the corrective matrix
that may replace its factor D/n0.

Every form sums a pair factor f(p_i, p_j) times w_ij r_ij/r_ij^2 over the neighbours within re_n,
times D/n0.
"""

from __future__ import annotations

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import KIND_FLUID
from mpsval.method.neighbours import restricted, within_rings
from mpsval.method.settings import Setting
from mpsval.method.stages.base import Concern


class PressureGradient(Concern):
    """The gradient's pair form; ``kernel`` names its compiled kernel."""

    option = "gradient"
    default = "cmps-corrected"
    doc = "the pair form of the pressure gradient"
    kernel: str
    #: whether the pair factor depends on p_i and p_j alone, not on p-hat over a neighbourhood
    pairwise = True

    def of(self, pos, p, nbrs: fk.Neighbours) -> np.ndarray:
        """The gradient of ``p`` at every particle over ``nbrs`` within re_n."""
        return getattr(fk, self.kernel)(pos, p, nbrs, self.lattice.re_n, self.lattice.n0_n)

    def __init__(self, options, lattice, fluid):
        super().__init__(options, lattice, fluid)
        #: (list, kinds, the lists of solid_part) of the last call
        self._solid_lists: tuple | None = None

    def solid_part(self, pos, p, nbrs: fk.Neighbours, kind) -> np.ndarray:
        """What the solid neighbours j add to ``of`` on the fluid rows (the solids' rows are not
        meaningful): the sum over those pairs, or with p-hat the gradient less the one without them
        (p-hat is a minimum over the neighbourhood, which the solids change)."""
        lists = self.solid_lists(nbrs, kind)
        if self.pairwise:
            return self.of(pos, p, lists[0])
        with_solids, without = lists
        return self.of(pos, p, with_solids) - self.of(pos, p, without)

    def solid_lists(self, nbrs: fk.Neighbours, kind) -> tuple[fk.Neighbours, ...]:
        """The lists that :meth:`solid_part` sums over, which depend on the list and the kinds alone:
        kept while the same list comes back with the same kinds (a Verlet list serves several steps)."""
        if self._solid_lists is not None and self._solid_lists[0] is nbrs and self._solid_lists[1] is kind:
            return self._solid_lists[2]
        solid = kind[: nbrs.n] != KIND_FLUID
        fluid = ~solid
        if self.pairwise:
            lists = (restricted(nbrs, fluid, solid),)
        else:
            # the solids change p-hat_i within one ring of them and so f_ij (through p-hat_j, cmps)
            # within two: the rows beyond are the same in both terms, and are left out of both (the
            # solids' rows stay in the first, for their own p-hat_j)
            changed = fluid & within_rings(nbrs, solid, 2)
            lists = (restricted(nbrs, changed | solid, np.ones_like(solid)), restricted(nbrs, changed, fluid))
        self._solid_lists = (nbrs, kind, lists)
        return lists


class StandardGradient(PressureGradient, value="standard"):
    """Eqs. 4-5: f = p_j - p-hat_i, p-hat_i the neighbourhood minimum (Koshizuka et al. 1998)."""

    kernel = "gradient_standard"
    pairwise = False


class PrintedCmpsGradient(PressureGradient, value="cmps"):
    """Eq. 14 as printed (Khayyer & Gotoh 2008): f = (p_i + p_j) - (p-hat_i + p-hat_j); its p-hat terms
    cancel the gradient of a linear pressure."""

    kernel = "gradient_cmps"
    pairwise = False


class CorrectedCmpsGradient(PressureGradient, value="cmps-corrected"):
    """Eq. 14 without its p-hat terms: f = p_i + p_j, antisymmetric pair forces."""

    kernel = "gradient_cmps_corrected"


class DifferenceGradient(PressureGradient, value="difference"):
    """Eq. 4 with p-hat_i = p_i: f = p_j - p_i, first-order consistent."""

    kernel = "gradient_difference"


class GradientCorrection(Concern):
    """What replaces the gradient's factor D/n0."""

    option = "gradient_correction"
    default = "none"
    doc = "the corrective matrix of Khayyer & Gotoh (2011) in place of the gradient's factor D/n0"

    def apply(self, gradient: np.ndarray, pos, nbrs: fk.Neighbours) -> np.ndarray:
        """The gradient with its factor replaced, over the gradient's own list."""
        raise NotImplementedError


class NoCorrection(GradientCorrection, value="none"):
    """D/n0 as printed."""

    def apply(self, gradient, pos, nbrs):
        return gradient


class CorrectiveMatrix(GradientCorrection, value="gc"):
    """C_i = [sum_j w_ij r_ij (x) r_ij / r_ij^2]^-1 (Khayyer & Gotoh 2011), computed at the predicted
    positions; with the difference form exact for linear p on any distribution. It breaks the
    antisymmetry of the CMPS pair forces."""

    settings = (Setting("gradient_correction_eigenvalue_ratio", 0.2,
                        "C_i falls back to (n0/D) I where M_i's smallest eigenvalue is not above this times its "
                        "largest (a line of particles: 0; a sheet two thick: 0.43-0.57)", 0.01, 0.9),)

    def apply(self, gradient, pos, nbrs):
        lattice = self.lattice
        matrices, _ = fk.gradient_correction_matrices(pos, nbrs, lattice.re_n, lattice.n0_n,
                                                      self.options.gradient_correction_eigenvalue_ratio)
        return fk.corrected_gradient(gradient, matrices, lattice.n0_n)
