"""Consistency ratios and convergence orders of the discrete operators at small sizes."""

import itertools
import math

import numpy as np
import pytest
import xarray as xr

from mpsval.vv import convergence as cv
from mpsval.vv.distributions import Distribution, lattice

# the module-scoped studies below are computed once: under pytest-xdist the module stays on one worker
pytestmark = pytest.mark.xdist_group("convergence")

RE = cv.RE_OVER_L0
#: lattice sums of O(100) terms agree to ~1e-14; exact ratios are checked to this
ROUND_OFF_RATIO = 1e-12


def lattice_offsets(dim, re_over_l0):
    """Integer lattice offsets k with 0 < |k| < re/l0: the reference neighbourhood, l0 = 1."""
    span = range(-math.ceil(re_over_l0), math.ceil(re_over_l0) + 1)
    k = np.array([o for o in itertools.product(span, repeat=dim) if any(o)], dtype=float)
    return k[np.linalg.norm(k, axis=1) < re_over_l0]


def predicted_ratios(dim, re):
    """The lattice-sum predictions of the consistency ratios that are not 1 (derived by Taylor
    expansion on the lattice, independently of the kernels): for u = G x, Eq. 25 gives
    -re tr(G) A2 with A2 = sum 1/r / dim; for a solenoidal quadratic, Eqs. 15-18 give
    -re/(2 n0) [(A + B) lap u_a + (C - 3 B) d^2 u_a/dx_a^2] with the lattice moments
    A = sum x^2/r^3, B = sum x^2 y^2/r^5, C = sum x^4/r^5."""
    k = lattice_offsets(dim, re)
    r = np.linalg.norm(k, axis=1)
    n0 = (re / r - 1.0).sum()
    inverse = (1.0 / r).sum()
    a = (k[:, 0] ** 2 / r**3).sum()
    b = (k[:, 0] ** 2 * k[:, 1] ** 2 / r**5).sum()
    c = (k[:, 0] ** 4 / r**5).sum()
    # HL (Khayyer & Gotoh 2010): C sum re/r^3 (phi_j - phi_i) = C re lap(phi) sum 1/r / (2 dim) for a
    # quadratic, C = (5 - dim)/n0 as published
    hl = (5 - dim) * re * inverse / (2 * dim * n0)
    sbv_shear = -re * (a + b) / (2.0 * n0)                  # u = (y^2, x^2[, ...]): d^2 u_a/dx_a^2 = 0
    sbv_stream = -re * ((a + b) + (c - 3.0 * b) / dim) / (2.0 * n0)  # d^2 u_x/dx^2 = lap u_x / dim
    # the normalised variant: true sign of grad w and n_S = (dim+3)/(2 dim (dim+2)) re sum 1/r for n0
    to_normalised = -n0 / ((dim + 3) / (2 * dim * (dim + 2)) * re * inverse)
    return {
        "number_density_rate:linear": re * inverse / dim / n0,
        "laplacian_hl:quadratic": hl,
        "viscous_sbv:shear quadratic": sbv_shear,
        "viscous_sbv:stream quadratic": sbv_stream,
        "viscous_sbv_normalised:shear quadratic": to_normalised * sbv_shear,
        "viscous_sbv_normalised:stream quadratic": to_normalised * sbv_stream,
    }


@pytest.fixture(scope="module")
def ratios():
    return cv.consistency((2, 3), RE)


EXACT_ON_LATTICE = ["number_density:uniform", "gradient_standard:linear", "gradient_cmps_corrected:linear",
                    "gradient_difference:linear", "gradient_difference_gc:linear", "gradient_standard_gc:linear",
                    "gradient_cmps_corrected_gc:linear",
                    "laplacian:quadratic", "viscous_laplacian:shear quadratic",
                    "viscous_laplacian:stream quadratic", "number_density_rate_normalised:linear",
                    "laplacian_hl_normalised:quadratic"]


@pytest.mark.parametrize("check", EXACT_ON_LATTICE)
def test_consistent_operators_are_exact_on_the_lattice(ratios, check):
    one = ratios.sel(consistency_check=check)
    np.testing.assert_allclose(one.consistency_ratio, 1.0, atol=ROUND_OFF_RATIO)
    assert float(one.consistency_residual.max()) <= ROUND_OFF_RATIO


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re", RE)
def test_inconsistent_ratios_match_their_lattice_sums(ratios, dim, re):
    for check, predicted in predicted_ratios(dim, re).items():
        measured = ratios.consistency_ratio.sel(space_dim=dim, consistency_check=check, re_over_l0=re).item()
        assert measured == pytest.approx(predicted, rel=ROUND_OFF_RATIO), check
        assert abs(predicted - 1.0) > 1e-3, "a finding: the paper's form is not consistent on the lattice"


@pytest.mark.parametrize("check", ["gradient_cmps:linear", "gradient_cmps_gc:linear"])
def test_cmps_gradient_of_a_linear_pressure_vanishes_on_the_lattice(ratios, check):
    # the finding on Eq. 14: p - p-hat is one constant for a linear p, so Eq. 14 gives zero; the
    # gradient correction is (Ds/n0) I inside the lattice and changes nothing
    assert float(abs(ratios.consistency_ratio.sel(consistency_check=check)).max()) <= ROUND_OFF_RATIO


def test_laplacian_omits_grad_div_of_the_stress(ratios):
    # u = (x^2, 0): div(2S) = (4, 0), lap u = (2, 0)
    np.testing.assert_allclose(ratios.consistency_ratio.sel(consistency_check="viscous_laplacian:compressible quadratic"),
                               0.5, rtol=ROUND_OFF_RATIO)


def test_rounded_positions_move_only_the_operators_discontinuous_at_re(ratios):
    changed = abs(ratios.rounded_consistency_ratio - ratios.consistency_ratio) > 1e-9
    # re/l0 = 2.1, 3.1: no lattice point at |k| = re/l0; 4.0: (4, 0), ... in 2-D and 3-D
    assert not bool(changed.sel(re_over_l0=[2.1, 3.1]).any())
    moved = set(ratios.check_operator.values[changed.sel(re_over_l0=4.0).any("space_dim").values])
    # (the kernels that do not vanish at r = re: grad w ~ re/r^2 and the HL weight re/r^3, also in the
    # void weight of the virtual surface particles, whose lattice sum leaves the points at r = re out)
    assert moved == {"viscous_sbv", "viscous_sbv_normalised", "number_density_rate", "number_density_rate_normalised",
                     "laplacian_hl", "laplacian_hl_normalised", "virtual_surface_laplacian_hl"}


def test_lattice_positions_are_exact_binary_fractions():
    # the study's spacing 3/N (N = 2^a 3^b) makes neighbour distances exact: at re/l0 = 4 the
    # points (4, 0) lie at exactly 4 l0
    pos = lattice(2, 48)
    diff = pos[4] - pos[0]
    assert diff[1] == 4 * (3.0 / 48) and diff[0] == 0.0


#: small studies: at N = 12 in 3-D no particle is farther than re + 2 l0 from the box at re = 4 l0
SMALL_STUDIES = {2: ((24, 48, 96, 192), RE), 3: ((12, 16, 24, 32), (2.1, 3.1))}


@pytest.fixture(scope="module", params=sorted(SMALL_STUDIES), ids=["2d", "3d"])
def regular_study(request):
    per_side, re = SMALL_STUDIES[request.param]
    errors = cv.convergence(cv.Levels({request.param: per_side}), re, distributions=(Distribution("regular", 0.0),))
    return cv.assess(xr.merge([errors, cv.consistency((request.param,), re)]))


CONSISTENT = ["gradient_standard", "gradient_cmps_corrected", "gradient_difference", "gradient_difference_gc",
              "gradient_standard_gc", "gradient_cmps_corrected_gc", "laplacian", "viscous_laplacian",
              "number_density_rate_normalised", "laplacian_hl_normalised"]


@pytest.mark.parametrize("name", CONSISTENT)
def test_consistent_operators_converge_at_order_two(regular_study, name):
    one = regular_study.sel(operator=name, distribution="regular")
    low, high = cv.CONSISTENT_ORDER
    for norm in ("l2", "linf"):
        order = one[f"observed_order_{norm}"]
        assert bool(((order >= low) & (order <= high)).all()), f"{norm}: {order.values}"
    np.testing.assert_array_equal(one.expected_order, 2.0)


@pytest.mark.parametrize("printed_name, check", [("number_density_rate", "linear"), ("laplacian_hl", "quadratic")])
def test_printed_form_plateaus_at_its_ratio(regular_study, printed_name, check):
    # Eq. 25 (HL as published) is kappa times its normalised variant, kappa its lattice ratio; with e
    # the relative error of the normalised one, the triangle inequality bounds the printed error by
    # |kappa - 1| +- kappa e: it plateaus at |kappa - 1| while e -> 0
    kappa = regular_study.consistency_ratio.sel(consistency_check=f"{printed_name}:{check}")
    printed = regular_study.error_l2.sel(operator=printed_name, distribution="regular")
    normalised = regular_study.error_l2.sel(operator=f"{printed_name}_normalised", distribution="regular")
    assert bool((abs(printed - abs(kappa - 1.0)) <= kappa * normalised + ROUND_OFF_RATIO).all())
    np.testing.assert_array_equal(regular_study.expected_order.sel(operator=printed_name,
                                                                   distribution="regular"), 0.0)


def test_cmps_gradient_does_not_converge_on_the_lattice(regular_study):
    # ratio 0: a relative error of 1 at every resolution; Eq. 14 is the gradient of p - p-hat,
    # O(re) smaller than that of p (measured: at most 5% here, hence 10%)
    one = regular_study.sel(operator="gradient_cmps", distribution="regular")
    np.testing.assert_allclose(one.error_l2, 1.0, atol=0.1)
    assert bool((one.order_check == cv.MISS).all()), "the 1.9-2.1 gate must report the paper's CMPS as a miss"


def test_number_density_is_exact_on_the_regular_lattice(regular_study):
    errors = regular_study.error_l2.sel(operator="number_density", distribution="regular")
    assert float(errors.max()) <= cv.ROUND_OFF
    assert bool(np.isnan(regular_study.observed_order_l2.sel(operator="number_density", distribution="regular")).all())


def test_observed_order_is_the_least_squares_slope_of_the_finest_levels():
    l0 = np.array([0.4, 0.2, 0.1, 0.05])
    errors = 3.0 * l0**2
    errors[0] = 1.0  # the coarsest level is outside the fit
    assert cv.observed_order(l0, errors) == pytest.approx(2.0, rel=1e-12)
    assert math.isnan(cv.observed_order(l0, np.array([1e-3, 1e-14, 1e-15, 1e-15])))


def test_order_rules_by_operator_kind_and_distribution():
    from mpsval.vv.operators import operator
    assert cv.order_rule(operator("laplacian"), 0.0) == ("consistent", 1.9, 2.1)
    assert cv.order_rule(operator("gradient_cmps"), 0.0)[0] == "consistent"
    assert cv.order_rule(operator("number_density_rate_normalised"), 0.0) == ("corrected", 1.0, math.inf)
    rule, low, high = cv.order_rule(operator("gradient_standard"), 0.1)
    assert rule == "signature" and math.isnan(low) and math.isnan(high)


def test_every_verified_operator_names_existing_option_values():
    from mpsval.method.options import CHOICES
    from mpsval.vv.conservation import METHODS
    from mpsval.vv.operators import OPERATORS

    for op in OPERATORS:
        if op.option.startswith("("):
            continue
        concern, values = op.option.split("(")[0].split("=")
        for value in values.split(","):
            assert value.strip() in CHOICES[concern.strip()], op.option
    for method in METHODS:
        assert method.value in CHOICES[method.concern]


@pytest.mark.parametrize(("dim", "per_side"), [(2, 24), (3, 12)])
def test_relaxed_distribution_comes_from_a_settling_run(dim, per_side):
    from mpsval.vv.distributions import RelaxedDistribution, lattice

    relaxed = RelaxedDistribution("relaxed", float("nan"))
    pos = relaxed.positions(dim, per_side)
    start = lattice(dim, per_side)
    assert pos.shape == start.shape and np.isfinite(pos).all()
    # every particle has moved off the lattice site it started from, but by less than a spacing
    moved = np.linalg.norm(pos - start, axis=1)
    l0 = 3.0 / per_side
    assert np.all(moved > 0.0) and moved.max() < l0
    # it settles: the column's top sinks (the lattice's top row is at 3 - l0/2), and in 3-D the water
    # moves across y too, not as the 2-D column extruded
    assert pos[:, -1].max() < start[:, -1].max()
    if dim == 3:
        assert np.abs(pos[:, 1] - start[:, 1]).max() > 1e-3 * l0
    np.testing.assert_array_equal(pos, relaxed.positions(dim, per_side))  # reproducible
