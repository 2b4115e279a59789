"""Free-surface stabilisation by space potential particles (mpsval.method.stages.surface_stabilisation; after Tsuruta et al.
2015, form derived in fortran/mps_free_surface_stabilisation.f90): the kernels against their twins,
the exact identity with the atmosphere's particles present, which particles get the term, its sign
at a still surface, and a still-tank run with the option on."""

import math

import numpy as np
import pytest
from conftest import perturbed_lattice
from test_kernels import RE_OVER_L0, assert_close

from mpsval.cases.builtin import builtin_case
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import GRADIENT_PAIR_FACTORS, ROLE_DIRICHLET, ROLE_UNKNOWN
from mpsval.method.options import method_options
from mpsval.method.stages.pressure_gradient import PressureGradient
from mpsval.method.step import Simulation
from mpsval.vv import convergence as cv
from mpsval.vv import distributions as dist
from mpsval.vv import manufactured as mf
from mpsval.vv.operators import OPERATORS, Stencil

FORMS = sorted(GRADIENT_PAIR_FACTORS)
#: sums of O(100) double terms in another order agree to a few ulp of their largest term
ROUND_OFF = 1e-12


def gradient(form, pos, p, nbrs, re, n0):
    return getattr(fk, PressureGradient.variants[form].kernel)(pos, p, nbrs, re, n0)


@pytest.fixture(params=RE_OVER_L0)
def setup(cloud, request):
    re = request.param
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    return cloud, fk.neighbours(cloud["pos"], 4.0), re, n0


@pytest.fixture(params=[(2, 2.1), (2, 3.1), (2, 4.0), (3, 2.1), (3, 3.1)], ids=lambda v: f"{v[0]}d-{v[1]}")
def surface(request):
    """A perturbed lattice large enough to have a bulk away from its free surface: positions, the
    neighbour list, re, n0, PPE roles (a sixth of the particles dummies, n* < 0.9 n0 Dirichlet) and a
    pressure with the solver's Dirichlet value 0."""
    dim, re = request.param
    pos = perturbed_lattice(dim, 24 if dim == 2 else 12, 0.2, seed=dim)
    rng = np.random.default_rng(dim)
    nbrs = fk.neighbours(pos, re)
    n0, _ = fk.reference_lattice(dim, re)
    kind = rng.choice([0, 0, 0, 0, 1, 2], size=len(pos)).astype(np.int64)
    role = fk.ppe_roles(kind, fk.number_density(pos, nbrs, re), n0, 0.9)
    p = np.where(role == ROLE_DIRICHLET, 0.0, rng.uniform(-1.0, 3.0, len(pos)))
    return pos, nbrs, re, n0, role, p


# --- the kernels against their twins ---------------------------------------------------------------

def test_receivers_match_their_twin(surface):
    pos, nbrs, re, _, role, _ = surface
    receives = fk.space_potential_receivers(pos, role, nbrs, re)
    assert receives.dtype == np.int64
    np.testing.assert_array_equal(receives, ref.space_potential_receivers(pos, role, nbrs, re))
    beside = (receives == 1) & (role == ROLE_UNKNOWN)
    left_out = (receives == 0) & (role == ROLE_UNKNOWN)
    assert beside.any() and left_out.any(), "the cloud should have unknowns on both sides of the rule"


@pytest.mark.parametrize("form", FORMS)
def test_gradient_term_matches_its_twin(setup, form):
    cloud, nbrs, re, n0 = setup
    # receivers at random, so that the neighbour part of Eq. 14's term is exercised as well
    receives = np.random.default_rng(7).integers(0, 2, len(cloud["pos"])).astype(np.int64)
    args = (cloud["pos"], cloud["p"], receives, nbrs, re, n0, form, 0.4)
    assert_close(fk.space_potential_gradient(*args), ref.space_potential_gradient(*args))


def test_kernels_are_bitwise_the_same_for_any_thread_count():
    pos = perturbed_lattice(2, 40, 0.2, seed=3)
    nbrs = fk.neighbours(pos, 3.1)
    n0, _ = fk.reference_lattice(2, 3.1)
    p = np.random.default_rng(4).uniform(-1.0, 3.0, len(pos))
    role = fk.ppe_roles(np.zeros(len(pos), dtype=np.int64), fk.number_density(pos, nbrs, 3.1), n0, 0.97)
    results = []
    threads_before = fk.threads()[0]
    try:
        for threads in (1, 2):
            fk.set_threads(threads)
            receives = fk.space_potential_receivers(pos, role, nbrs, 3.1)
            results.append([receives] + [fk.space_potential_gradient(pos, p, receives, nbrs, 3.1, n0, form, 0.2)
                                         for form in FORMS])
    finally:
        fk.set_threads(threads_before)
    for single, double in zip(*results, strict=True):
        assert single.tobytes() == double.tobytes()


def test_wrappers_refuse_bad_arguments(setup):
    cloud, nbrs, re, n0 = setup
    ones = np.ones(len(cloud["pos"]), dtype=np.int64)
    with pytest.raises(ValueError, match="gradient = 'sph'"):
        fk.space_potential_gradient(cloud["pos"], cloud["p"], ones, nbrs, re, n0, "sph")
    with pytest.raises(ValueError, match="receives must be 0 or 1"):
        fk.space_potential_gradient(cloud["pos"], cloud["p"], 2 * ones, nbrs, re, n0, "cmps")
    with pytest.raises(ValueError, match="role must be"):
        fk.space_potential_receivers(cloud["pos"], 3 * ones, nbrs, re)


# --- the identity: the term stands for the atmosphere's particles -------------------------------------

def cut_lattice(pos, p_s, seed):
    """A pressure >= p_s below the mid-height plane (random, so that no lattice symmetry helps) and
    p_s above it: the liquid mask and p."""
    height = pos[:, -1]
    liquid = height <= 0.5 * (height.min() + height.max())
    rng = np.random.default_rng(seed)
    p = p_s + 1.0 + 0.3 * pos[:, 0] + (height.max() - height) + rng.uniform(0.0, 0.5, len(pos))
    return liquid, np.where(liquid, p, p_s)


def truncated_and_completed(pos, p, liquid, re, n0, form, p_s):
    """(gradient of the whole lattice, of the liquid alone, of the liquid plus the term) on the liquid."""
    role = np.where(liquid, ROLE_UNKNOWN, ROLE_DIRICHLET).astype(np.int64)
    receives = fk.space_potential_receivers(pos, role, fk.neighbours(pos, re), re)[liquid]
    sub, p_sub = np.ascontiguousarray(pos[liquid]), np.ascontiguousarray(p[liquid])
    nbrs = fk.neighbours(sub, re)
    whole = gradient(form, pos, p, fk.neighbours(pos, re), re, n0)[liquid]
    alone = gradient(form, sub, p_sub, nbrs, re, n0)
    term = fk.space_potential_gradient(sub, p_sub, np.ascontiguousarray(receives), nbrs, re, n0, form, p_s)
    return whole, alone, alone + term


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("dim", [2, 3])
def test_term_equals_the_atmosphere_particles_on_the_lattice(dim, form):
    per_side = 16 if dim == 2 else 12
    pos = dist.lattice(dim, per_side, float(per_side))  # l0 = 1
    p_s = 0.3
    liquid, p = cut_lattice(pos, p_s, seed=dim)
    for re in RE_OVER_L0:
        n0, _ = fk.reference_lattice(dim, re)
        whole, alone, completed = truncated_and_completed(pos, p, liquid, re, n0, form, p_s)
        # rows whose whole support lies on the lattice (point-symmetric)
        rows = dist.interior(pos, float(per_side), re)[liquid]
        scale = np.abs(whole[rows]).max()
        assert np.abs(completed - whole)[rows].max() <= ROUND_OFF * scale, (re, form)
        assert np.abs(alone - whole)[rows].max() >= 0.1 * scale, "the cut must matter on the checked rows"


@pytest.mark.parametrize("form", FORMS)
def test_receivers_are_the_particles_whose_support_reaches_the_atmosphere(form):
    pos = dist.lattice(2, 16, 16.0)
    liquid, _ = cut_lattice(pos, 0.0, seed=1)
    role = np.where(liquid, ROLE_UNKNOWN, ROLE_DIRICHLET).astype(np.int64)
    distance = np.linalg.norm(pos[:, None, :] - pos[None, ~liquid, :], axis=2).min(axis=1)
    receives = fk.space_potential_receivers(pos, role, fk.neighbours(pos, 2.1), 2.1)
    np.testing.assert_array_equal(receives[liquid] == 1, distance[liquid] < 2.1)


def test_standard_form_is_exact_on_a_disordered_cut_and_the_others_are_not():
    # Eqs. 4-5: the void's factor p_s - min(p-hat_i, p_s) is 0 whenever p >= p_s, so the term is
    # exact whatever the void's kernel sum; the other forms need sum over the void = -d_i, which
    # disorder breaks
    pos = perturbed_lattice(2, 16, 0.2, seed=9)
    p_s = 0.3
    liquid, p = cut_lattice(pos, p_s, seed=2)
    n0, _ = fk.reference_lattice(2, 2.1)
    rows = (np.minimum(pos, 15.0 - pos).min(axis=1) > 2.1 + 0.2)[liquid]
    for form in FORMS:
        whole, _, completed = truncated_and_completed(pos, p, liquid, 2.1, n0, form, p_s)
        error = np.abs(completed - whole)[rows].max() / np.abs(whole[rows]).max()
        assert (error <= ROUND_OFF) == (form == "standard"), (form, error)


# --- which particles get it ----------------------------------------------------------------------------

@pytest.mark.parametrize("form", FORMS)
def test_no_term_without_a_free_surface_neighbour(surface, form):
    pos, nbrs, re, n0, role, p = surface
    receives = fk.space_potential_receivers(pos, role, nbrs, re)
    term = fk.space_potential_gradient(pos, p, receives, nbrs, re, n0, form, 0.0)
    assert not term[receives == 0].any(), "rows away from the surface must be exactly zero"
    assert np.abs(term[receives == 1]).max() > 0.0


def test_disordered_bulk_gets_no_term():
    # d_i /= 0 on a perturbed lattice (disorder, not a void): no Dirichlet particle, no term
    pos = perturbed_lattice(2, 20, 0.2, seed=5)
    nbrs = fk.neighbours(pos, 2.1)
    n0, _ = fk.reference_lattice(2, 2.1)
    role = np.full(len(pos), ROLE_UNKNOWN, dtype=np.int64)
    receives = fk.space_potential_receivers(pos, role, nbrs, 2.1)
    p = np.random.default_rng(6).uniform(0.0, 3.0, len(pos))
    assert not receives.any()
    interior = np.minimum(pos, 19.0 - pos).min(axis=1) > 3.0
    assert np.abs(fk.concentration_gradient(pos, nbrs, 2.1, n0)[interior]).min(axis=0).max() > 0.0
    for form in FORMS:
        assert not fk.space_potential_gradient(pos, p, receives, nbrs, 2.1, n0, form, 0.0).any()


# --- sign at a still surface ---------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_first_layer_of_a_still_tank_is_pushed_out_less(dim, re_over_l0):
    """cmps-corrected, p = rho g (H - z) with the top layer Dirichlet at 0: the term changes the
    acceleration -grad p/rho of a receiving unknown by -term/rho = (D/(rho n0)) p_i d_i, d_i pointing
    into the liquid, so the outward push p_i d_i of the p_i + p_j form is removed."""
    rho, g, l0 = 1000.0, 9.81, 0.01
    per_side = 24 if dim == 2 else 12
    pos = dist.lattice(dim, per_side, per_side * l0)
    top = pos[:, -1].max()
    p = rho * g * (top - pos[:, -1])
    role = np.where(pos[:, -1] == top, ROLE_DIRICHLET, ROLE_UNKNOWN).astype(np.int64)
    re = re_over_l0 * l0
    n0, _ = fk.reference_lattice(dim, re_over_l0, l0)
    nbrs = fk.neighbours(pos, re)
    receives = fk.space_potential_receivers(pos, role, nbrs, re)
    term = fk.space_potential_gradient(pos, p, receives, nbrs, re, n0, "cmps-corrected", 0.0)
    centre = np.all(np.abs(pos[:, :-1] - per_side * l0 / 2) < per_side * l0 / 2 - re, axis=1)
    first_layer = centre & np.isclose(pos[:, -1], top - l0)
    assert first_layer.any() and receives[first_layer].all()
    change = -term[:, -1] / rho
    # (D/n0) d_i is the concentration gradient over the same neighbours
    expected = p / rho * fk.concentration_gradient(pos, nbrs, re, n0)[:, -1]
    beside = centre & (role == ROLE_UNKNOWN) & (receives == 1)
    np.testing.assert_allclose(change[beside], expected[beside], rtol=ROUND_OFF, atol=ROUND_OFF * g)
    assert (change[first_layer] < -1e-3 * g).all(), "the first layer must be pushed upwards less"
    without = -gradient("cmps-corrected", pos, p, nbrs, re, n0)[first_layer, -1] / rho - g
    print(f"{dim}-D re = {re_over_l0} l0: first-layer a_z {without.mean():+.3f} m/s^2 without the term, "
          f"{without.mean() + change[first_layer].mean():+.3f} with it")
    if dim == 2 and re_over_l0 == 2.1:
        # a finding: with one void neighbour, mirrored, the p_i + p_j form is the gradient of the odd
        # continuation of p, which for hydrostatics is the linear one: the first layer is in balance
        # without the term, and with it sinks (the atmosphere at 0 is a kink of p)
        assert np.abs(without).max() <= 1e-9 * g
        np.testing.assert_allclose(change[first_layer], -0.075, atol=1e-3)


# --- the registry and the solver -------------------------------------------------------------------------

SPACE_POTENTIAL = [op for op in OPERATORS if op.family == "identity" and op.name.startswith("space_potential")]


def test_registry_has_an_identity_entry_per_form_exact_on_the_lattice():
    assert sorted(op.option.split("gradient = ")[1].rstrip(")") for op in SPACE_POTENTIAL) == FORMS
    ratios = cv.consistency((2, 3), RE_OVER_L0)
    for op in SPACE_POTENTIAL:
        assert cv.order_rule(op, 0.0)[0] == "identity"
        one = ratios.sel(consistency_check=f"{op.name}:linear")
        np.testing.assert_allclose(one.consistency_ratio, 1.0, atol=ROUND_OFF)
        assert float(one.consistency_residual.max()) <= ROUND_OFF
        assert np.isnan(cv.order_rule(op, 0.0)[1])


def test_registry_rows_reach_the_atmosphere():
    # the checked rows are ones the atmosphere acts on: its particles change their gradient
    dim, re = 2, 2.1
    per_side = 2 * math.ceil(re + cv.EDGE_MARGIN_OVER_L0) + 3
    pos = dist.lattice(dim, per_side, float(per_side))
    stencil = Stencil.build(pos, fk.neighbours(pos, re), re, 1.0)
    field = mf.linear_scalar(dim)
    for op in SPACE_POTENTIAL:
        rows = dist.interior(pos, float(per_side), re + cv.EDGE_MARGIN_OVER_L0) & op.rows(stencil)
        exact = op.exact(stencil, field)[rows]
        assert np.abs(exact - field.gradient(pos)[rows]).max() > 0.1, op.name
        assert np.isnan(op.discrete(stencil, field)[~op.rows(stencil)]).all()


def test_still_tank_with_space_potential_stays_hydrostatic():
    """The built-in tank (H = 0.2 m) at dx = 0.02 m, cmps with the option on, 600 steps (0.6 s at
    dt_max): the time-mean pressure over the second half against rho g (H - z) at each fluid
    particle's time-mean height."""
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options("cmps", {"free_surface_stabilisation": "space-potential"}), 0.02)
    nf, steps = sim.n_fluid, 600
    pressure, height = np.zeros(nf), np.zeros(nf)
    for k in range(steps):
        sim.step()
        if k >= steps // 2:
            pressure += sim.particles.p[:nf] / (steps - steps // 2)
            height += sim.particles.pos[:nf, -1] / (steps - steps // 2)
    rho_g_h = case.rho * 9.81 * 0.2
    error = np.sqrt(np.mean(((pressure - case.rho * 9.81 * (0.2 - height)) / rho_g_h) ** 2))
    print(f"time-mean hydrostatic field error {error:.4f}")
    # 15 % of rho g H: this run gave 0.129 when the test was written and the same run with
    # free_surface_stabilisation = none 0.169, so the bound also fails when the term is not applied
    assert error <= 0.15
