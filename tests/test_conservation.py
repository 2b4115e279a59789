"""Momentum invariants of the pair forces on random clouds."""

import numpy as np
import pytest

from mpsval.vv import conservation as cons

#: a figure a million times the conserved bound cannot come from round-off (~1e-16, measured),
#: so a method above it does not conserve
NOT_CONSERVED = 1e6 * cons.CONSERVED
METHODS = {m.name: m for m in cons.METHODS}


@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def cloud(request):
    return cons.Cloud.build(request.param, 3000 if request.param == 2 else 5000, seed=7)


def figures(cloud, method):
    return cons.invariants(cloud.pos, METHODS[method].force(cloud))


@pytest.mark.parametrize("method", ["gradient=cmps", "gradient=cmps-corrected"])
def test_cmps_pressure_forces_conserve_linear_and_angular_momentum(cloud, method):
    linear, angular = figures(cloud, method)
    assert linear <= cons.CONSERVED
    assert angular <= cons.CONSERVED


def test_standard_gradient_is_the_negative_control(cloud):
    # Eq. 13: the pair forces of Eq. 4 are neither equal and opposite nor radial
    linear, angular = figures(cloud, "gradient=standard")
    assert linear > NOT_CONSERVED
    assert angular > NOT_CONSERVED


@pytest.mark.parametrize("method", ["viscosity=laplacian", "viscosity=sbv", "viscosity=sbv-normalised"])
def test_viscous_forces_conserve_linear_momentum(cloud, method):
    # (u_j - u_i) and S_ij . grad_i w_ij change sign with (i, j): equal and opposite pair forces
    linear, _ = figures(cloud, method)
    assert linear <= cons.CONSERVED


def test_the_figures_see_a_net_force_and_torque():
    # one particle pushed along x at (0, 1): linear figure 1, angular figure 1
    pos = np.array([[0.0, 1.0], [1.0, 1.0]])
    force = np.array([[1.0, 0.0], [0.0, 0.0]])
    assert cons.invariants(pos, force) == pytest.approx((1.0, 1.0))
    # an equal and opposite radial pair: both zero
    assert cons.invariants(pos, np.array([[1.0, 0.0], [-1.0, 0.0]])) == (0.0, 0.0)


def test_dataset_flags_agree_with_the_figures():
    ds = cons.conservation({2: 800, 3: 1500})
    bound = float(ds.conserved_bound)
    linear_conserved = (ds.pairwise_linear_momentum <= bound).astype(int)
    angular_conserved = (ds.pairwise_angular_momentum <= bound).astype(int)
    np.testing.assert_array_equal(linear_conserved.values, np.broadcast_to(ds.pairs_antisymmetric.values, (2, ds.sizes["method"])))
    np.testing.assert_array_equal(angular_conserved.values, np.broadcast_to(ds.pairs_radial.values, (2, ds.sizes["method"])))
