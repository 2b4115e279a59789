"""The gradient correction (GC) of Khayyer & Gotoh (2011) and the difference gradient (mpsval.method.stages.pressure_gradient):
the kernels against their twins, exactness for linear fields, the lattice, the fallback, the
momentum it costs, its convergence order, and a step of the solver with it."""

import math

import numpy as np
import pytest
from test_kernels import assert_close

from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.method.options import MethodOptions, OptionError, method_options
from mpsval.vv import conservation as cons
from mpsval.vv import convergence as cv
from mpsval.vv import distributions as dist
from mpsval.vv.operators import Stencil, operator, relative_errors

RATIO = MethodOptions().gradient_correction_eigenvalue_ratio
FORMS = ["gradient_standard", "gradient_cmps", "gradient_cmps_corrected", "gradient_difference"]
EPS = np.finfo(np.float64).eps
#: a linear pressure p = P0 + G . r, its gradient G
P0, G = 2.0, np.array([1.3, -0.7, 0.4])


def pair_sum(pos, nbrs, re, values):
    """sum_j values(i, j, r_ij) over the pairs 0 < r_ij < re of every i (independent of the kernels)."""
    i, j = nbrs.rows(), nbrs.indices
    r = np.linalg.norm(pos[j] - pos[i], axis=1)
    inside = r < re
    return np.bincount(i[inside], weights=values(i[inside], j[inside], r[inside]), minlength=len(pos))


def minimum_neighbour_pressure(pos, p, nbrs, re):
    """p-hat_i = min(p_i, p_j over 0 < r_ij < re) (Eq. 5)."""
    i, j = nbrs.rows(), nbrs.indices
    inside = np.linalg.norm(pos[j] - pos[i], axis=1) < re
    p_hat = p.copy()
    np.minimum.at(p_hat, i[inside], p[j[inside]])
    return p_hat


@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def random_cloud(request):
    """A Poisson cloud (no lattice left) with its list at re = 3.1 l0 and a random pressure."""
    dim = request.param
    count = 1500 if dim == 2 else 3000
    pos = dist.random_cloud(dim, count, seed=5)
    l0 = count ** (-1.0 / dim)
    re = 3.1 * l0
    n0, _ = fk.reference_lattice(dim, 3.1, l0)
    p = np.random.default_rng(dim).uniform(-1.0, 3.0, count)
    return pos, fk.neighbours(pos, re), re, n0, p


# --- the kernels against their twins -----------------------------------------------------------

def test_matrices_match_their_twin_on_a_random_cloud(random_cloud):
    pos, nbrs, re, n0, _ = random_cloud
    matrices, inverted = fk.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    twin_matrices, twin_inverted = ref.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    np.testing.assert_array_equal(inverted, twin_inverted)
    assert 0 < np.count_nonzero(~inverted) < 0.1 * len(pos), "the cloud should exercise both branches"
    assert_close(matrices, twin_matrices)
    np.testing.assert_array_equal(matrices, matrices.transpose(0, 2, 1))  # symmetric to the last bit


@pytest.mark.parametrize("form", FORMS)
def test_corrected_gradients_match_their_twins_on_a_random_cloud(random_cloud, form):
    pos, nbrs, re, n0, p = random_cloud
    matrices, _ = fk.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    fortran = fk.corrected_gradient(getattr(fk, form)(pos, p, nbrs, re, n0), matrices, n0)
    twin = ref.corrected_gradient(getattr(ref, form)(pos, p, nbrs, re, n0), matrices, n0)
    assert_close(fortran, twin)
    assert_close(fk.gradient_difference(pos, p, nbrs, re, n0), ref.gradient_difference(pos, p, nbrs, re, n0))


def test_wrappers_refuse_bad_input(random_cloud):
    pos, nbrs, re, n0, p = random_cloud
    for ratio in (0.0, 1.0, np.nan):
        with pytest.raises(ValueError, match="min_eigenvalue_ratio must lie in"):
            fk.gradient_correction_matrices(pos, nbrs, re, n0, ratio)
    matrices, _ = fk.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    grad = fk.gradient_difference(pos, p, nbrs, re, n0)
    with pytest.raises(ValueError, match="grad must have shape"):
        fk.corrected_gradient(grad[:-1].copy(), matrices, n0)
    with pytest.raises(ValueError, match=r"matrices must be an \(n, dim, dim\)"):
        fk.corrected_gradient(grad, matrices[:, :1, :].copy(), n0)


# --- exactness ---------------------------------------------------------------------------------

def test_difference_with_gc_is_exact_for_linear_fields_on_a_random_cloud(random_cloud):
    # C_i sum_j w (G.r_ij) r_ij/r_ij^2 = C_i M_i G = G wherever M_i is inverted. Round-off bound,
    # per particle: each p carries ~eps |p| from its evaluation, so p_j - p_i errs by ~eps (|p_i| +
    # |p_j|) and the pair term by w/r times that; C_i scales the sum by at most ||C_i||_2. The other
    # roundings (weights, products, C_i itself) are relative, ~eps kappa^2 |G| with kappa <= 1/RATIO,
    # two decades below. Factor 4 of margin; measured at most a quarter of the bound without it.
    pos, nbrs, re, n0, _ = random_cloud
    g = G[: pos.shape[1]]
    p = P0 + pos @ g
    matrices, inverted = fk.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    corrected = fk.corrected_gradient(fk.gradient_difference(pos, p, nbrs, re, n0), matrices, n0)
    error = np.linalg.norm(corrected - g, axis=1)
    spread = pair_sum(pos, nbrs, re, lambda i, j, r: ref.weight(r, re) * (abs(p[i]) + abs(p[j])) / r)
    bound = 4.0 * EPS * np.linalg.norm(matrices, ord=2, axis=(1, 2)) * spread
    assert np.all(error[inverted] <= bound[inverted])
    assert float(bound[inverted].max()) < 1e-9 * np.linalg.norm(g), "the bound must be a round-off bound"
    # without the correction the same form is off by O(1) on this cloud, and so are the other forms with it
    plain = np.linalg.norm(fk.gradient_difference(pos, p, nbrs, re, n0) - g, axis=1)
    assert float(np.median(plain[inverted])) > 0.05 * np.linalg.norm(g)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", [2.1, 3.1, 4.0])
def test_gc_changes_nothing_inside_the_lattice(dim, re_over_l0):
    # on the square/cubic lattice sum_j w r (x) r/r^2 = (n0/Ds) I by cubic symmetry, so C_i = (Ds/n0) I
    per_side = 2 * math.ceil(re_over_l0) + 3
    pos = dist.lattice(dim, per_side, float(per_side))
    nbrs = fk.neighbours(pos, re_over_l0)
    n0, _ = fk.reference_lattice(dim, re_over_l0)
    inside = dist.interior(pos, float(per_side), re_over_l0 + 0.5)
    matrices, inverted = fk.gradient_correction_matrices(pos, nbrs, re_over_l0, n0, RATIO)
    assert inside.sum() >= 1 and inverted[inside].all()
    np.testing.assert_allclose(matrices[inside], np.broadcast_to(dim / n0 * np.eye(dim), matrices[inside].shape),
                               rtol=0, atol=1e-14 * dim / n0)
    p = np.random.default_rng(1).normal(size=len(pos))
    for form in FORMS:
        plain = getattr(fk, form)(pos, p, nbrs, re_over_l0, n0)
        corrected = fk.corrected_gradient(plain, matrices, n0)
        assert_close(corrected[inside], plain[inside])
    # near the faces the support is truncated and GC does act
    assert not np.allclose(matrices[~inside], dim / n0 * np.eye(dim))


def test_the_other_forms_add_a_multiple_of_the_first_moment_and_are_not_exact():
    # With f_ij = (p_j - p_i) + e_ij the corrected gradient is the exact difference form plus
    # C_i sum_j e_ij w r_ij/r_ij^2: e_ij = p_i - p-hat_i (Eqs. 4-5), 2 p_i (Eq. 14 without p-hat),
    # 2 p_i - p-hat_i - p-hat_j (Eq. 14). The first two are multiples of C_i sum_j w r/r^2 =
    # (n0/Ds) C_i grad C_i (grad C the concentration gradient), which vanishes only where the stencil
    # is symmetric. Measured here on a perturbed lattice (jitter 0.1 l0, re = 2.1 l0, l0 = 1,
    # p = 2 + G.r over a 24 x 24 patch) as the relative L2 error over the interior.
    pos = dist.lattice(2, 24, 24.0, 0.1)
    re = 2.1
    nbrs = fk.neighbours(pos, re)
    n0, _ = fk.reference_lattice(2, re)
    p = P0 + pos @ G[:2]
    matrices, inverted = fk.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    assert inverted.all()
    gc = {form: fk.corrected_gradient(getattr(fk, form)(pos, p, nbrs, re, n0), matrices, n0) for form in FORMS}
    first_moment = fk.corrected_gradient(fk.concentration_gradient(pos, nbrs, re, n0), matrices, n0)
    p_hat = minimum_neighbour_pressure(pos, p, nbrs, re)
    scale = np.abs(gc["gradient_standard"]).max()
    assert np.abs(gc["gradient_standard"] - gc["gradient_difference"]
                  - (p - p_hat)[:, None] * first_moment).max() <= 1e-12 * scale
    assert np.abs(gc["gradient_cmps_corrected"] - gc["gradient_difference"]
                  - 2.0 * p[:, None] * first_moment).max() <= 1e-12 * np.abs(gc["gradient_cmps_corrected"]).max()
    inside = dist.interior(pos, 24.0, re + 2.0)
    exact = np.broadcast_to(G[:2], pos.shape)
    errors = {form: relative_errors(value[inside], exact[inside])[0] for form, value in gc.items()}
    print("relative L2 error of GC for a linear p, perturbed lattice 0.1 l0, re 2.1 l0:",
          {form: f"{e:.2e}" for form, e in errors.items()})
    assert errors["gradient_difference"] <= 1e-12
    for form in ("gradient_standard", "gradient_cmps", "gradient_cmps_corrected"):
        assert errors[form] > 1e-2, form


# --- the fallback ------------------------------------------------------------------------------

def two_neighbours(angle):
    """Particle 0 at the origin with neighbours at unit distance, `angle` apart: equal weights, so
    M_0 has eigenvalues w (1 +- cos angle) and lambda_min/lambda_max = (1 - cos)/(1 + cos)."""
    half = angle / 2.0
    return np.array([[0.0, 0.0], [math.cos(half), math.sin(half)], [math.cos(half), -math.sin(half)]])


def test_two_neighbours_on_a_line_and_an_isolated_particle_fall_back():
    # particle 0 between two neighbours on the x axis (M_0 of rank 1), particle 3 alone
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [10.0, 10.0]])
    re = 2.1
    nbrs = fk.neighbours(pos, re)
    n0, _ = fk.reference_lattice(2, re)
    matrices, inverted = fk.gradient_correction_matrices(pos, nbrs, re, n0, RATIO)
    np.testing.assert_array_equal(inverted, [False, False, False, False])
    np.testing.assert_array_equal(matrices, np.broadcast_to(2.0 / n0 * np.eye(2), (4, 2, 2)))
    p = np.array([1.0, 3.0, -2.0, 5.0])
    for form in FORMS:
        plain = getattr(fk, form)(pos, p, nbrs, re, n0)
        corrected = fk.corrected_gradient(plain, matrices, n0)
        assert np.all(np.isfinite(corrected))
        np.testing.assert_allclose(corrected, plain, rtol=1e-15, atol=0.0)
    # in 3-D: neighbours in a plane leave M_i singular
    flat = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 9.0]])
    n0_3, _ = fk.reference_lattice(3, re)
    _, inverted = fk.gradient_correction_matrices(flat, fk.neighbours(flat, re), re, n0_3, RATIO)
    np.testing.assert_array_equal(inverted, [False, False, False, False, False])


def test_the_fallback_threshold_is_the_eigenvalue_ratio():
    # ratio r of two neighbours at angle a: cos a = (1 - r)/(1 + r); just above the threshold M_0 is
    # inverted (and C_0 M_0 = I), just below it falls back
    re = 2.1
    n0, _ = fk.reference_lattice(2, re)
    for ratio, kept in ((1.05 * RATIO, True), (0.95 * RATIO, False)):
        pos = two_neighbours(math.acos((1.0 - ratio) / (1.0 + ratio)))
        matrices, inverted = fk.gradient_correction_matrices(pos, fk.neighbours(pos, re), re, n0, RATIO)
        assert bool(inverted[0]) is kept
        rij = pos[1:] - pos[0]
        moment = ((re - 1.0) * rij[:, :, None] * rij[:, None, :]).sum(axis=0)  # w(1) = re - 1, r = 1
        expected = np.eye(2) if kept else 2.0 / n0 * moment
        np.testing.assert_allclose(matrices[0] @ moment, expected, atol=1e-13)


def test_the_default_ratio_separates_lines_from_sheets():
    # the justification of gradient_correction_eigenvalue_ratio (MethodOptions): rows of 40
    # particles jittered by +-0.2 l0 (20 draws); every particle of the top row of a two-row sheet or
    # of a 12-row block keeps its correction, every particle of a single row falls back
    rng = np.random.default_rng(12)
    for re in (2.1, 3.1, 4.0):
        n0, _ = fk.reference_lattice(2, re)
        for rows, corrected in ((1, False), (2, True), (12, True)):
            for _ in range(20):
                x, z = np.meshgrid(np.arange(40.0), np.arange(float(rows)), indexing="ij")
                pos = np.stack([x.ravel(), z.ravel()], axis=1) + rng.uniform(-0.2, 0.2, (40 * rows, 2))
                _, inverted = fk.gradient_correction_matrices(pos, fk.neighbours(pos, re), re, n0, RATIO)
                away_from_ends = (x.ravel() > re + 1) & (x.ravel() < 38 - re) & (z.ravel() == rows - 1)
                assert np.all(inverted[away_from_ends] == corrected), (re, rows)


def test_the_options_carry_the_correction_and_its_ratio():
    assert MethodOptions().gradient_correction == "none"
    assert method_options("cmps", {"gradient_correction": "gc"}).gradient_correction == "gc"
    with pytest.raises(OptionError, match="gradient_correction = 'yes' is not allowed"):
        MethodOptions(gradient_correction="yes")
    for ratio in (0.0, 0.95):
        with pytest.raises(OptionError, match="gradient_correction_eigenvalue_ratio"):
            MethodOptions(gradient_correction_eigenvalue_ratio=ratio)


# --- momentum ----------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def momentum_cloud(request):
    # the clouds of tests/test_conservation.py
    return cons.Cloud.build(request.param, 3000 if request.param == 2 else 5000, seed=7)


def test_gc_costs_cmps_its_momentum_conservation(momentum_cloud):
    # GC multiplies the pair forces of i by C_i and those of j by C_j: once C_i != C_j they are no
    # longer equal and opposite. Measured on these clouds (re = 3.1 l0): linear 0.025 (2-D) and
    # 0.0038 (3-D), angular 0.025 and 0.0030. The figure depends on the draw: over the seeds 1-12
    # linear 9.4e-4 to 0.025 (2-D) and 5.8e-4 to 5.7e-3 (3-D), angular down to 3.5e-5 (2-D). The
    # stated lower bounds, 1e-4 linear and 1e-5 angular, lie below every draw and eight decades
    # above the round-off that cmps-corrected stays within.
    methods = {m.name: m for m in cons.METHODS}
    plain = cons.invariants(momentum_cloud.pos, methods["gradient=cmps-corrected"].force(momentum_cloud))
    corrected = cons.invariants(momentum_cloud.pos,
                                methods["gradient=cmps-corrected,gradient_correction=gc"].force(momentum_cloud))
    print(f"{momentum_cloud.pos.shape[1]}-D: cmps-corrected {plain}, with gc {corrected}")
    assert max(plain) <= cons.CONSERVED
    linear, angular = corrected
    assert linear > 1e-4
    assert angular > 1e-5


def test_the_archive_records_the_gc_variants():
    ds = cons.conservation({2: 400})
    gc = [name for name in ds.method.values if name.endswith("gradient_correction=gc")]
    assert len(gc) == 4
    assert (ds.with_options.sel({"method": gc}) == "gradient_correction = gc").all()
    assert not ds.pairs_antisymmetric.sel({"method": gc}).any()
    assert bool((ds.pairwise_linear_momentum.sel({"method": gc}) > ds.conserved_bound).all())


# --- convergence -------------------------------------------------------------------------------

def test_difference_with_gc_converges_at_first_order_on_perturbed_lattices():
    # the registry entry under the rule of mpsval.vv.convergence: exact for linear fields, so the
    # quadratic remainder of an asymmetric stencil, O(l0), leads; the standard form with GC keeps
    # its (p_i - p-hat_i) term and does not converge
    jittered = dist.Distribution("perturbed-0.10", 0.1)
    assert cv.order_rule(operator("gradient_difference_gc"), jittered.jitter) == ("first-order", 0.9, math.inf)
    assert cv.order_rule(operator("gradient_difference_gc"), math.nan)[0] == "signature"
    assert cv.order_rule(operator("gradient_standard_gc"), jittered.jitter)[0] == "signature"
    per_side = (24, 48, 96, 192)
    l0 = np.array([dist.BOX / n for n in per_side])
    for re_over_l0 in (2.1, 4.0):
        errors = {"gradient_difference_gc": [], "gradient_standard_gc": []}
        for n, spacing in zip(per_side, l0, strict=True):
            pos = jittered.positions(2, n)
            stencil = Stencil.build(pos, fk.neighbours(pos, re_over_l0 * spacing), re_over_l0, spacing)
            inside = dist.interior(pos, dist.BOX, (re_over_l0 + cv.EDGE_MARGIN_OVER_L0) * spacing)
            for name, values in errors.items():
                op = operator(name)
                field = op.smooth_field(2)
                values.append(relative_errors(op.discrete(stencil, field)[inside], op.exact(stencil, field)[inside])[0])
        order = cv.observed_order(l0, np.array(errors["gradient_difference_gc"]))
        print(f"re = {re_over_l0} l0: difference + gc errors {np.round(errors['gradient_difference_gc'], 6)}, "
              f"order {order:.2f}; standard + gc {np.round(errors['gradient_standard_gc'], 3)}")
        assert order >= cv.FIRST_ORDER_MIN_ORDER
        assert cv.observed_order(l0, np.array(errors["gradient_standard_gc"])) < 0.5


# --- the solver --------------------------------------------------------------------------------

def test_a_step_of_the_tank_with_gc():
    # The built-in tank (H = 0.2 m, dx = H/20) with its own method (cmps-hs) and gradient_correction
    # = gc, against the same step without it. The PPE comes before the gradient, so the first
    # step's pressure is the same; inside the fluid (three spacings from walls and surface) the
    # stencils are whole lattices, C_i = (Ds/n0) I, and the velocities agree to round-off; at the
    # surface and the walls GC acts. Over ten steps the pressure stays within 0.2 rho g H of
    # rho g (H - z) at every fluid particle (measured: at most 0.136 with gc, 0.106 without).
    from mpsval.cases.builtin import builtin_case
    from mpsval.method.step import Simulation

    case = builtin_case("hydrostatic")
    rho_g, depth = case.rho * 9.81, 0.2
    runs = {gc: Simulation(case, method_options("cmps-hs", {"gradient_correction": gc}), case.dx) for gc in ("none", "gc")}
    nf = runs["gc"].n_fluid
    x0, z0 = runs["gc"].particles.pos[:nf].T.copy()
    stats = {gc: sim.step() for gc, sim in runs.items()}
    velocity = {gc: sim.particles.vel[:nf] for gc, sim in runs.items()}
    g_dt = 9.81 * stats["gc"].dt
    np.testing.assert_array_equal(runs["gc"].particles.p, runs["none"].particles.p)
    margin = 3 * case.dx
    inside = (z0 > margin) & (z0 < z0.max() - margin) & (x0 > x0.min() + margin) & (x0 < x0.max() - margin)
    difference = np.abs(velocity["gc"] - velocity["none"]).max(axis=1)
    assert inside.sum() > 100
    assert difference[inside].max() <= 1e-12 * g_dt
    assert difference[~inside].max() > 1e-3 * g_dt
    sim = runs["gc"]
    for _ in range(10):
        p, z = sim.particles.p[:nf], sim.particles.pos[:nf, 1]
        assert np.abs(p - rho_g * (depth - z)).max() <= 0.2 * rho_g * depth
        sim.step()
