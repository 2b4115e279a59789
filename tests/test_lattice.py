"""The reference lattice of a run (mpsval.method.lattice) in 2-D and 3-D: every constant against a NumPy
sum over the square or cubic lattice, independent of the Fortran lattice routines."""

import numpy as np
import pytest
from conftest import lattice_points

from mpsval.method.lattice import ReferenceLattice

#: sums of O(100-1000) terms in another order agree to a few ulp of their total
ROUND_OFF = 1e-12
L0 = 0.02


def numpy_constants(dim: int, re_over_l0: float) -> dict[str, float]:
    """Each constant of ReferenceLattice at radius re_over_l0 (in l0) from the lattice points by hand."""
    k, r = lattice_points(dim, re_over_l0)
    w = re_over_l0 / r - 1.0  # Eq. 9, dimensionless in r/l0
    n0 = w.sum()
    below = k[:, -1] <= 0.0
    return {
        "n0": n0,
        "lam": L0**2 * (r**2 * w).sum() / n0,  # Eq. 7
        "inverse_distance_sum": (1.0 / (r * L0)).sum(),
        "count0": len(r),
        # a particle on a flat surface: the lattice points below and level with it
        "asymmetry_flat": np.linalg.norm((w[below, None] * k[below] / r[below, None]).sum(axis=0)) / n0,
        "void_density_flat": w[~below].sum(),
        "hl_weight_sum": (re_over_l0 * L0 / (r * L0) ** 3).sum(),
    }


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize(("re_n", "re_lap"), [(2.1, 4.0), (3.1, 3.1)])
def test_every_lattice_constant_is_its_numpy_lattice_sum(dim, re_n, re_lap):
    lattice = ReferenceLattice.build(dim, L0, re_n, re_lap)
    at_n, at_lap = numpy_constants(dim, re_n), numpy_constants(dim, re_lap)
    print(f"{dim}-D re_n = {re_n}: n0 {at_n['n0']:.6g}, N0 {at_n['count0']}, |F_flat| {at_n['asymmetry_flat']:.6g}, "
          f"V_flat {at_n['void_density_flat']:.6g}; re_lap = {re_lap}: n0 {at_lap['n0']:.6g}, "
          f"lambda/l0^2 {at_lap['lam'] / L0**2:.6g}")
    assert lattice.dim == dim
    assert (lattice.re_n, lattice.re_lap) == pytest.approx((re_n * L0, re_lap * L0), rel=1e-15)
    expected = {"n0_n": at_n["n0"], "n0_lap": at_lap["n0"], "lam": at_lap["lam"],
                "inverse_distance_sum_n": at_n["inverse_distance_sum"],
                "inverse_distance_sum_lap": at_lap["inverse_distance_sum"],
                "asymmetry_flat_n": at_n["asymmetry_flat"], "void_density_flat": at_n["void_density_flat"],
                "hl_weight_sum_lap": at_lap["hl_weight_sum"]}
    for name, value in expected.items():
        assert getattr(lattice, name) == pytest.approx(value, rel=ROUND_OFF), name
    assert lattice.count0_n == at_n["count0"]


def test_the_3d_counts_by_hand():
    # re = 2.1 l0 on the cubic lattice: the 6 faces (r = 1), 12 edges (sqrt 2), 8 corners (sqrt 3) and
    # the 6 points at r = 2; (2, 1, 0) is at sqrt 5 = 2.236 > 2.1
    assert ReferenceLattice.build(3, L0, 2.1, 4.0).count0_n == 6 + 12 + 8 + 6
    assert ReferenceLattice.build(2, L0, 2.1, 4.0).count0_n == 12
