"""Particle shifting after the correction step (Lind et al. 2012) with the MPS kernel."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.method.settings import Setting
from mpsval.method.stages.base import Concern

if TYPE_CHECKING:
    from mpsval.method.neighbours import NeighbourCache


class Shifting(Concern):
    """The shift of the fluid particles after the correction."""

    option = "shifting"
    default = "none"
    doc = "particle shifting after the correction step (Lind et al. 2012)"

    def shift(self, pos, vel, surface: np.ndarray, dt: float, cache: NeighbourCache, n_fluid: int) -> None:
        """The fluid rows of ``pos``, in place, from the corrected positions and this step's surface flags."""
        raise NotImplementedError


class NoShifting(Shifting, value="none"):
    """No shifting."""

    def shift(self, pos, vel, surface, dt, cache, n_fluid):
        return None


class LindShifting(Shifting, value="lind"):
    """dr_i = -A l0 |u_i| dt grad C_i, grad C over every neighbour within re_n (walls and dummies too,
    so that a wall does not draw fluid into it); at free-surface particles the component along the
    normal -grad C/|grad C| is removed (the free-surface correction of Lind et al.), and |dr_i| is
    capped. Velocities are not corrected for the shift (Lind et al. interpolate them): the shift is a
    small fraction of the step's own displacement |u| dt wherever the particles are nearly regular."""

    settings = (
        Setting("shifting_coefficient", 2.0, "A in dr = -A l0 |u| dt grad C (Lind et al. 2012; they report 1-6 working)",
                0.0, 10.0),
        Setting("shifting_max_over_l0", 0.2, "the cap |dr| <= cap l0 of one shift (Lind et al. 2012)", 0.0, 0.5),
    )

    def shift(self, pos, vel, surface, dt, cache, n_fluid):
        options, lattice, nf = self.options, self.lattice, n_fluid
        lists, _ = cache.get(pos)
        grad_c = fk.concentration_gradient(pos, lists.near, lattice.re_n, lattice.n0_n)[:nf]
        speed = np.sqrt((vel[:nf] ** 2).sum(axis=1))
        dr = -(options.shifting_coefficient * lattice.l0 * dt * speed)[:, None] * grad_c
        at_surface = surface[:nf]
        g = grad_c[at_surface]
        size = np.sqrt((g**2).sum(axis=1))
        normal = -g / np.where(size > 0.0, size, 1.0)[:, None]
        dr[at_surface] -= (dr[at_surface] * normal).sum(axis=1)[:, None] * normal
        length = np.sqrt((dr**2).sum(axis=1))
        cap = options.shifting_max_over_l0 * lattice.l0
        dr *= np.minimum(1.0, cap / np.where(length > 0.0, length, 1.0))[:, None]
        pos[:nf] += dr
