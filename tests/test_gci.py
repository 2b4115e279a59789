"""The Grid Convergence Index of Celik et al. (2008) on quantities with known answers."""

import math

import numpy as np
import pytest
import xarray as xr

from mpsval.vv import gci

#: fine to coarse, non-constant ratios r21 = 1.7, r32 = 30/17
SPACINGS = (0.01, 0.017, 0.03)


def _values(exact, coefficient, order, signs=(1, 1, 1)):
    return [exact + sign * coefficient * h**order for sign, h in zip(signs, SPACINGS, strict=True)]


@pytest.mark.parametrize(("order", "coefficient"), [(2.0, 3.0), (1.3, -0.8)])
def test_power_law_gives_its_order_and_exact_value(order, coefficient):
    result = gci.grid_convergence_index(SPACINGS, _values(1.5, coefficient, order))
    assert result.convergence_class == "monotonic" and result.order_converged
    assert result.r21 != pytest.approx(result.r32)
    assert result.observed_order == pytest.approx(order, abs=1e-10)
    assert result.phi_ext21 == pytest.approx(1.5, abs=1e-12)
    assert result.e_ext21 == pytest.approx(abs(coefficient) * SPACINGS[0] ** order / 1.5, rel=1e-8)
    growth = result.r21**order
    assert result.gci_fine21 == pytest.approx(1.25 * result.e_a21 / (growth - 1), rel=1e-12)


def test_alternating_error_gives_its_order_through_s_minus_one():
    """phi_i = phi_exact + (-1)^(i+1) C h_i^p0: eps32/eps21 = -r21^p0 (r32^p0 + 1)/(r21^p0 + 1), so
    the fixed point with s = -1 is p0 exactly (derived here from Celik et al. 2008, Eq. 3)."""
    result = gci.grid_convergence_index(SPACINGS, _values(2.0, 5.0, 1.7, signs=(1, -1, 1)))
    assert result.convergence_class == "oscillatory" and result.order_converged
    assert result.observed_order == pytest.approx(1.7, abs=1e-10)


def _celik_spacings(*cells):
    """Celik et al. (2008), Table 1: 2-D grids, h = (1/N)^(1/2)."""
    return tuple(n**-0.5 for n in cells)


def test_celik_table_1_monotonic_column():
    """Inputs and printed results of the first column of Celik et al. (2008), Table 1. Its r32 = 1.33
    is below the campaign's 1.5 (Celik et al. ask for more than 1.3), so the rule is relaxed here."""
    result = gci.grid_convergence_index(_celik_spacings(18000, 8000, 4500), (6.063, 5.972, 5.863), min_ratio=1.3)
    assert result.convergence_class == "monotonic"
    assert round(result.observed_order, 2) == 1.53
    assert result.phi_ext21 == pytest.approx(6.1685, abs=5e-5)
    assert round(100 * result.e_a21, 1) == 1.5
    assert round(100 * result.e_ext21, 1) == 1.7
    assert round(100 * result.gci_fine21, 1) == 2.2


def test_celik_table_1_oscillatory_column():
    """Third column of Celik et al. (2008), Table 1: R < 0, p computed with s = -1."""
    result = gci.grid_convergence_index(_celik_spacings(18000, 4500, 980), (6.0042, 5.9624, 6.0909))
    assert result.convergence_class == "oscillatory"
    assert round(result.observed_order, 1) == 1.5
    assert result.phi_ext21 == pytest.approx(6.0269, abs=5e-5)
    assert round(100 * result.e_a21, 1) == 0.7
    assert round(100 * result.e_ext21, 1) == 0.4
    assert round(100 * result.gci_fine21, 1) == 0.5


@pytest.mark.parametrize(("phi", "kind"), [
    ((1.0, 1.1, 1.3), "monotonic"),
    ((1.0, 1.1, 0.9), "oscillatory"),
    ((1.0, 1.3, 1.4), "divergent"),
    ((1.0, 1.25, 1.5), "divergent"),  # R = 1 exactly: equal differences
    ((1.0, 1.1, 1.1), "divergent"),   # eps32 = 0, eps21 != 0
    ((1.0, 1.0, 1.3), "converged"),   # eps21 = 0: R = 0
    ((1.0, 1.0, 1.0), "converged"),   # all equal: R = 0/0
])
def test_convergence_classes(phi, kind):
    h = (1.0, 2.0, 4.0)
    result = gci.grid_convergence_index(h, phi)
    assert result.convergence_class == kind
    ordered = kind in ("monotonic", "oscillatory")
    assert result.order_converged is ordered
    for name in ("observed_order", "phi_ext21", "e_ext21", "gci_fine21"):
        assert math.isfinite(getattr(result, name)) is ordered, name
    assert result.e_a21 == pytest.approx(abs(phi[1] - phi[0]) / phi[0])
    assert math.isnan(result.convergence_ratio) is (phi[2] == phi[1])


def test_iteration_that_does_not_settle_is_flagged():
    """r32 > r21^2: q grows faster than ln r21 and the fixed point repels the iteration."""
    h = (1.0, 1.5, 4.5)
    result = gci.grid_convergence_index(h, [1.0 + 0.1 * x**2 for x in h])
    assert result.convergence_class == "monotonic"
    assert not result.order_converged and result.order_iterations == gci.ORDER_MAX_ITERATIONS
    assert math.isnan(result.observed_order) and math.isnan(result.gci_fine21)


@pytest.mark.parametrize(("h", "name"), [((1.0, 1.4, 2.8), "r21 = h2/h1"), ((1.0, 2.0, 2.9), "r32 = h3/h2")])
def test_refinement_ratio_below_1_5_is_refused(h, name):
    with pytest.raises(ValueError, match=rf"refinement ratio {name} = 1\.4\d* is below 1\.5"):
        gci.grid_convergence_index(h, (1.0, 1.1, 1.3))


def test_resolutions_out_of_order_are_refused():
    with pytest.raises(ValueError, match="h1 < h2 < h3"):
        gci.grid_convergence_index((4.0, 2.0, 1.0), (1.0, 1.1, 1.3))


def test_dataset_round_trips_through_netcdf(tmp_path):
    results = {
        "impact_peak": gci.grid_convergence_index(SPACINGS, _values(9.0e3, 2.0e6, 2.0)),
        "impact_instant": gci.grid_convergence_index(SPACINGS, (0.5, 0.4, 0.7)),
        "plateau_mean": gci.grid_convergence_index(SPACINGS, (1.0, 1.0, 1.2)),
    }
    units = {"impact_peak": "Pa", "impact_instant": "s", "plateau_mean": "Pa"}
    dataset = gci.solution_verification_dataset(results, units, "dam-break-lobovsky")
    path = tmp_path / "sv.nc"
    dataset.to_netcdf(path, engine="netcdf4")
    with xr.open_dataset(path, engine="netcdf4") as back:
        back = back.load()
    assert list(back.quantity.values) == list(results)
    assert list(back.quantity_units.values) == ["Pa", "s", "Pa"]
    flags = back.convergence_class.attrs["flag_meanings"].split()
    assert [flags[int(v)] for v in back.convergence_class.values] == ["monotonic", "oscillatory", "converged"]
    assert back.observed_order.values[0] == pytest.approx(2.0, abs=1e-10)
    np.testing.assert_array_equal(np.isnan(back.gci_fine21.values), [False, False, True])
    assert back.order_converged.values.tolist() == [1, 1, 0]
    assert back.gci_fine21.attrs["units"] == "1" and "fine-grid convergence index" in back.gci_fine21.attrs["long_name"]
    assert back.h1.attrs["units"] == "m"
    assert "units" not in back.phi1.attrs and "quantity_units" in back.phi1.attrs["comment"]
    assert back.attrs["references"].startswith("Celik, I. B.") and back.attrs["case"] == "dam-break-lobovsky"
    xr.testing.assert_identical(back, dataset)
