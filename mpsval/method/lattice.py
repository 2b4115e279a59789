"""The reference lattice of a run: every constant that normalises an operator, computed once.

Each constant is a sum over the neighbours of an interior particle of the square (2-D) or cubic
(3-D) lattice of spacing l0 (the particle spacing dx), from the kernels of ``mps_weight``,
``mps_surface_asymmetry``, ``mps_virtual_surface`` and ``mps_laplacian_hl``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from mpsval.kernels import compiled as fk
from mpsval.method.settings import Setting


@dataclass(frozen=True)
class ReferenceLattice:
    """The lattice constants at the two kernel radii: re_n (number density, gradient, free surface)
    and re_lap (Laplacian, viscosity)."""

    settings: ClassVar[tuple[Setting, ...]] = (
        Setting("re_n_over_l0", 2.1, "kernel radius of the number density and the gradient, in l0 (Koshizuka & Oka 1996, 2-D)",
                1.0, 6.0),
        Setting("re_lap_over_l0", 4.0, "kernel radius of the Laplacian, in l0 (Koshizuka & Oka 1996, 2-D)", 1.0, 6.0),
    )

    dim: int
    l0: float
    #: re_n and re_lap in metres
    re_n: float
    re_lap: float
    #: n0 (Eq. 8) at re_n and at re_lap; lambda (Eq. 7) at re_lap
    n0_n: float
    n0_lap: float
    lam: float
    #: sum of 1/r over the lattice neighbours within re_n and within re_lap
    inverse_distance_sum_n: float
    inverse_distance_sum_lap: float
    #: number N0 of lattice neighbours within re_n
    count0_n: int
    #: |F_flat|: the asymmetry of a particle on a flat lattice surface, within re_n
    asymmetry_flat_n: float
    #: V_flat: the number density of the void above a flat lattice surface, within re_n
    void_density_flat: float
    #: the lattice sum of the HL pair weight re/r^3 within re_lap
    hl_weight_sum_lap: float

    @classmethod
    def build(cls, dim: int, l0: float, re_n_over_l0: float, re_lap_over_l0: float) -> ReferenceLattice:
        n0_n, _ = fk.reference_lattice(dim, re_n_over_l0, l0)
        n0_lap, lam = fk.reference_lattice(dim, re_lap_over_l0, l0)
        return cls(dim, l0, re_n_over_l0 * l0, re_lap_over_l0 * l0, n0_n, n0_lap, lam,
                   fk.lattice_inverse_distance_sum(dim, re_n_over_l0, l0),
                   fk.lattice_inverse_distance_sum(dim, re_lap_over_l0, l0),
                   fk.lattice_neighbour_count(dim, re_n_over_l0), fk.lattice_surface_asymmetry(dim, re_n_over_l0),
                   fk.lattice_surface_void_density(dim, re_n_over_l0),
                   fk.lattice_hl_weight_sum(dim, re_lap_over_l0, l0))
