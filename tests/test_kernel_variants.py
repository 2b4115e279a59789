"""The lattice-consistent operator variants (not in Gotoh & Khayyer 2008) against their NumPy
twins, and the lattice sum that normalises them."""

import numpy as np
import pytest
from test_kernels import RE_OVER_L0, assert_close

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref


@pytest.fixture(params=RE_OVER_L0)
def setup(cloud, request):
    re = request.param
    nbrs = fk.neighbours(cloud["pos"], 4.0)
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    return cloud, nbrs, re, n0, fk.lattice_inverse_distance_sum(cloud["dim"], re)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_lattice_inverse_distance_sum(dim, re_over_l0):
    total = fk.lattice_inverse_distance_sum(dim, re_over_l0, 0.01)
    # the twin sums the same O(100) terms in another order
    assert total == pytest.approx(ref.lattice_inverse_distance_sum(dim, re_over_l0, 0.01), rel=1e-13)


def test_lattice_inverse_distance_sum_by_hand():
    # re = 2.1 l0 in 2-D: 4 neighbours at l0, 4 at sqrt(2) l0, 4 at 2 l0
    assert fk.lattice_inverse_distance_sum(2, 2.1) == pytest.approx(4 + 4 / np.sqrt(2.0) + 2, rel=1e-15)
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        fk.lattice_inverse_distance_sum(1, 2.1)


#: the arguments of each variant from (cloud, nbrs, re, n0, sum_inv_r)
VARIANT_ARGUMENTS = {
    "gradient_cmps_corrected": lambda c, nbrs, re, n0, s: (c["pos"], c["p"], nbrs, re, n0),
    "viscous_sbv_normalised": lambda c, nbrs, re, n0, s: (c["pos"], c["u"], nbrs, re, s, 1e-6),
    "number_density_rate_normalised": lambda c, nbrs, re, n0, s: (c["pos"], c["u"], nbrs, re, n0, s),
}


@pytest.mark.parametrize("name", VARIANT_ARGUMENTS)
def test_variant_matches_its_twin(setup, name):
    args = VARIANT_ARGUMENTS[name](*setup)
    assert_close(getattr(fk, name)(*args), getattr(ref, name)(*args))


def test_variants_refuse_bad_constants(setup):
    cloud, nbrs, re, n0, _ = setup
    with pytest.raises(ValueError, match="sum_inv_r must be positive"):
        fk.viscous_sbv_normalised(cloud["pos"], cloud["u"], nbrs, re, 0.0, 1e-6)
    with pytest.raises(ValueError, match="nu must be non-negative"):
        fk.viscous_sbv_normalised(cloud["pos"], cloud["u"], nbrs, re, 1.0, -1.0)
    with pytest.raises(ValueError, match="sum_inv_r must be positive"):
        fk.number_density_rate_normalised(cloud["pos"], cloud["u"], nbrs, re, n0, np.nan)


# --- free surface and shifting ------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_neighbour_count(dim):
    for re_over_l0 in RE_OVER_L0:
        assert fk.lattice_neighbour_count(dim, re_over_l0) == ref.lattice_neighbour_count(dim, re_over_l0)
    # re = 2.1 l0 in 2-D: 4 at l0, 4 at sqrt(2) l0, 4 at 2 l0
    assert fk.lattice_neighbour_count(2, 2.1) == 12


def test_neighbour_count_and_counted_roles_match_their_twins(setup):
    cloud, nbrs, re, n0, _ = setup
    count = fk.neighbour_count(cloud["pos"], nbrs, re)
    assert count.dtype == np.int64
    np.testing.assert_array_equal(count, ref.neighbour_count(cloud["pos"], nbrs, re))
    nd = fk.number_density(cloud["pos"], nbrs, re)
    count0 = fk.lattice_neighbour_count(cloud["dim"], re)
    args = (cloud["kind"], nd, n0, 0.97, count, count0, 0.85)
    roles = fk.ppe_roles_counted(*args)
    np.testing.assert_array_equal(roles, ref.ppe_roles_counted(*args))
    # the count criterion only ever keeps particles in the PPE that the number density flags
    plain = fk.ppe_roles(cloud["kind"], nd, n0, 0.97)
    assert np.all((roles == plain) | ((plain == 1) & (roles == 0)))
    assert np.count_nonzero(roles == 1) > 0, "the cloud should have free-surface particles left"


def test_concentration_gradient_matches_its_twin(setup):
    cloud, nbrs, re, n0, _ = setup
    args = (cloud["pos"], nbrs, re, n0)
    assert_close(fk.concentration_gradient(*args), ref.concentration_gradient(*args))


@pytest.mark.parametrize("name", ["neumann_wall_term", "solid_pressure"])
def test_neumann_wall_kernels_match_their_twins(setup, name):
    cloud, nbrs, re, n0, _ = setup
    gravity = np.zeros(cloud["dim"])
    gravity[-1] = -9.81
    gravity[0] = 1.5  # a tilted gravity exercises every component
    if name == "neumann_wall_term":
        args = (cloud["pos"], cloud["kind"], gravity, 1000.0, nbrs, re, n0, 1.3)
    else:
        args = (cloud["pos"], cloud["p"], cloud["kind"], gravity, 1000.0, nbrs, re)
    assert_close(getattr(fk, name)(*args), getattr(ref, name)(*args))
