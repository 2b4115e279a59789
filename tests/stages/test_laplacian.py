"""The higher-order Laplacian (HL) of Khayyer & Gotoh (2010) in its two forms, laplacian = hl (the
published constant (5 - D)/n0) and hl-normalised (2D/(re sum_lattice 1/r)): kernels against their
twins, exactness and ratio on the lattice, the PPE matrix and Neumann wall term built with it, and
a step of the solver."""

import itertools
import math

import numpy as np
import pytest
from conftest import perturbed_lattice
from stage_cases import L0, tank_lattice
from test_kernels import RE_OVER_L0, assert_close

from mpsval.cases.builtin import builtin_case
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import INFO_COINCIDENT, KIND_FLUID, ROLE_DIRICHLET, ROLE_EXCLUDED, ROLE_UNKNOWN
from mpsval.method.options import method_options
from mpsval.method.step import Simulation

#: lattice sums of O(100) terms and their products with quadratic values agree to ~1e-14
ROUND_OFF = 1e-12


def coefficients(dim, re_over_l0, l0=1.0):
    """(published, normalised) HL constants at re = re_over_l0 l0, from the kernels."""
    n0, _ = fk.reference_lattice(dim, re_over_l0, l0)
    sum_inv_r = fk.lattice_inverse_distance_sum(dim, re_over_l0, l0)
    return fk.hl_coefficient(dim, n0), fk.hl_normalised_coefficient(dim, re_over_l0 * l0, sum_inv_r)


def lattice_sums_by_hand(dim, re_over_l0):
    """n0 (Eq. 8) and sum 1/r over the integer offsets 0 < |k| < re/l0 (l0 = 1), independently of the kernels."""
    span = range(-math.ceil(re_over_l0), math.ceil(re_over_l0) + 1)
    k = np.array([o for o in itertools.product(span, repeat=dim) if any(o)], dtype=float)
    r = np.linalg.norm(k, axis=1)
    r = r[r < re_over_l0]
    return float((re_over_l0 / r - 1.0).sum()), float((1.0 / r).sum())


# --- kernels against their twins ---------------------------------------------------------------

@pytest.fixture(params=RE_OVER_L0)
def setup(cloud, request):
    re = request.param
    nbrs = fk.neighbours(cloud["pos"], 4.0)
    return cloud, nbrs, re, coefficients(cloud["dim"], re)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_coefficients_match_their_twins(dim, re_over_l0):
    n0, _ = fk.reference_lattice(dim, re_over_l0, 0.01)
    sum_inv_r = fk.lattice_inverse_distance_sum(dim, re_over_l0, 0.01)
    re = re_over_l0 * 0.01
    assert fk.hl_coefficient(dim, n0) == pytest.approx(ref.hl_coefficient(dim, n0), rel=1e-15)
    assert fk.hl_normalised_coefficient(dim, re, sum_inv_r) == pytest.approx(
        ref.hl_normalised_coefficient(dim, re, sum_inv_r), rel=1e-15)
    with pytest.raises(ValueError, match="dim must be 2 or 3"):
        fk.hl_coefficient(1, n0)
    with pytest.raises(ValueError, match="sum_inv_r must be positive"):
        fk.hl_normalised_coefficient(dim, re, 0.0)


def test_scalar_operator_matches_its_twin(setup):
    cloud, nbrs, re, constants = setup
    for coefficient in constants:
        args = (cloud["pos"], cloud["p"], nbrs, re, coefficient)
        assert_close(fk.laplacian_hl(*args), ref.laplacian_hl(*args))


def test_matrix_and_wall_term_match_their_twins(setup):
    cloud, nbrs, re, (_, coefficient) = setup
    pos, kind, p = cloud["pos"], cloud["kind"], cloud["p"]
    nd = fk.number_density(pos, nbrs, re)
    n0, _ = fk.reference_lattice(cloud["dim"], re)
    role = fk.ppe_roles(kind, nd, n0, 0.97)
    assert {ROLE_UNKNOWN, ROLE_DIRICHLET, ROLE_EXCLUDED} <= set(role.tolist()), "every role must take part"
    matrix, dirichlet = fk.laplacian_matrix_hl(pos, role, p, nbrs, re, coefficient)
    twin_matrix, twin_dirichlet = ref.laplacian_matrix_hl(pos, role, p, nbrs, re, coefficient)
    assert_close(matrix.toarray(), twin_matrix.toarray())
    assert_close(dirichlet, twin_dirichlet)
    gravity = np.zeros(cloud["dim"])
    gravity[0], gravity[-1] = 1.5, -9.81  # a tilted gravity exercises every component
    args = (pos, kind, gravity, 1000.0, nbrs, re, coefficient)
    assert_close(fk.neumann_wall_term_hl(*args), ref.neumann_wall_term_hl(*args))


def test_coincident_particles_return_the_info_code():
    pos = perturbed_lattice(2, 6, 0.1, seed=4)
    pos[7] = pos[8]
    nbrs = fk.neighbours(pos, 3.1)
    _, coefficient = coefficients(2, 3.1)
    n = len(pos)
    with pytest.raises(fk.KernelError, match="same position") as caught:
        fk.laplacian_hl(pos, np.zeros(n), nbrs, 3.1, coefficient)
    assert (caught.value.kernel, caught.value.info) == ("laplacian_hl", INFO_COINCIDENT)
    with pytest.raises(fk.KernelError, match="same position") as caught:
        fk.laplacian_matrix_hl(pos, np.zeros(n, dtype=np.int64), np.zeros(n), nbrs, 3.1, coefficient)
    assert (caught.value.kernel, caught.value.info) == ("laplacian_matrix_hl", INFO_COINCIDENT)
    kind = np.zeros(n, dtype=np.int64)
    kind[8] = 1  # a wall particle on top of a fluid one
    with pytest.raises(fk.KernelError, match="same position") as caught:
        fk.neumann_wall_term_hl(pos, kind, np.array([0.0, -9.81]), 1000.0, nbrs, 3.1, coefficient)
    assert (caught.value.kernel, caught.value.info) == ("neumann_wall_term_hl", INFO_COINCIDENT)


# --- the lattice: exactness of hl-normalised, the ratio of hl ----------------------------------

def lattice_with_quadratic(dim, re_over_l0):
    """A lattice of spacing 1/2 (neighbour distances exact in binary), the quadratic
    phi = sum_ab H_ab x_a x_b + g.x + 1 with a full, asymmetric H on it, lap phi = 2 tr(H), and
    the particles whose kernel support lies inside the lattice."""
    l0 = 0.5
    per_side = 2 * math.ceil(re_over_l0) + 5 if dim == 2 else 2 * math.ceil(re_over_l0) + 3
    pos = perturbed_lattice(dim, per_side, 0.0, seed=0, l0=l0)
    h = np.arange(1.0, dim * dim + 1.0).reshape(dim, dim) * np.array([1.0, -0.5, 0.3][:dim])
    phi = np.einsum("na,ab,nb->n", pos, h, pos) + pos @ np.linspace(0.2, 0.9, dim) + 1.0
    margin = (re_over_l0 + 0.5) * l0
    inside = np.all((pos >= margin) & (pos <= (per_side - 1) * l0 - margin), axis=1)
    assert inside.sum() >= 1
    return pos, phi, 2.0 * np.trace(h), inside, l0


def hl_of_a_quadratic(dim, re_over_l0):
    """The HL Laplacian of lattice_with_quadratic's field with each constant: {"published": ...,
    "normalised": ...}, the exact value and the particles inside; and the two constants."""
    pos, phi, exact, inside, l0 = lattice_with_quadratic(dim, re_over_l0)
    re = re_over_l0 * l0
    constants = dict(zip(("published", "normalised"), coefficients(dim, re_over_l0, l0), strict=True))
    nbrs = fk.neighbours(pos, re)
    return {name: fk.laplacian_hl(pos, phi, nbrs, re, c) for name, c in constants.items()}, exact, inside, constants


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_hl_normalised_is_exact_for_quadratics_on_the_lattice(dim, re_over_l0):
    # catches: a wrong normalising constant (factor, dimension), a wrong pair weight (power of r)
    # and a wrong sign. Off-diagonal H_ab and the linear part cancel by the lattice's symmetry,
    # the diagonal ones need C sum re/r^3 x_a^2 = 2 for each a
    lap, exact, inside, _ = hl_of_a_quadratic(dim, re_over_l0)
    np.testing.assert_allclose(lap["normalised"][inside], exact, rtol=ROUND_OFF)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("re_over_l0", RE_OVER_L0)
def test_published_hl_ratio_is_the_ratio_of_the_constants(dim, re_over_l0):
    # catches: a published constant other than (5 - D)/n0. On the lattice the published form is
    # the normalised one times C_published / C_normalised = (5 - D) re sum 1/r / (2D n0), here from
    # lattice sums counted by hand; it tends to (5 - D)/2 in the continuum, so 2-D stays above 1.5
    lap, exact, inside, constants = hl_of_a_quadratic(dim, re_over_l0)
    n0, sum_inv_r = lattice_sums_by_hand(dim, re_over_l0)  # l0 = 1: re sum 1/r and n0 do not depend on l0
    ratio = (5 - dim) * re_over_l0 * sum_inv_r / (2 * dim * n0)
    assert constants["published"] / constants["normalised"] == pytest.approx(ratio, rel=ROUND_OFF)
    np.testing.assert_allclose(lap["published"][inside] / exact, ratio, rtol=ROUND_OFF)
    if dim == 2:
        assert ratio > 1.5


def test_published_hl_ratio_by_hand_at_re_2_1():
    # 2-D, re = 2.1 l0: 4 neighbours at l0, 4 at sqrt 2 l0, 4 at 2 l0
    inverse = 4.0 + 4.0 / math.sqrt(2.0) + 2.0
    n0 = 2.1 * inverse - 12.0
    published, normalised = coefficients(2, 2.1)
    assert published / normalised == pytest.approx(3.0 * 2.1 * inverse / (4.0 * n0), rel=1e-14)
    assert published / normalised == pytest.approx(2.126, abs=5e-4)


# --- the PPE matrix ---------------------------------------------------------------------------

@pytest.fixture(params=[2, 3], ids=["2d", "3d"])
def ppe_cloud(request):
    """A perturbed lattice (spacing 1, jitter 0.2) with every role: excluded bottom layers,
    Dirichlet top layers and both scattered at random over a strip x < 3; a random field; the HL
    constants at re = 3.1. Away from the strip and the layers, rows have only unknown neighbours."""
    dim = request.param
    per_side = 16 if dim == 2 else 12
    pos = perturbed_lattice(dim, per_side, 0.2, seed=20 + dim)
    re = 3.1
    nbrs = fk.neighbours(pos, re)
    rng = np.random.default_rng(30 + dim)
    role = rng.choice([ROLE_UNKNOWN] * 4 + [ROLE_DIRICHLET, ROLE_EXCLUDED], size=len(pos)).astype(np.int64)
    role[pos[:, 0] > 2.5] = ROLE_UNKNOWN
    role[pos[:, -1] < 1.5] = ROLE_EXCLUDED
    role[pos[:, -1] > per_side - 2.5] = ROLE_DIRICHLET
    phi = rng.normal(size=len(pos))
    return pos, nbrs, re, role, phi, coefficients(dim, re)


def test_matrix_rows_apply_the_scalar_operator(ppe_cloud):
    # catches: matrix entries, diagonal or Dirichlet part that are not those of the HL operator.
    # A row whose neighbours are all unknowns is the operator itself; any row, with the Dirichlet
    # part taken with p = phi, is the operator over the particles that are not excluded
    pos, nbrs, re, role, phi, constants = ppe_cloud
    unknown = role == ROLE_UNKNOWN
    kept = role != ROLE_EXCLUDED
    rows = nbrs.rows()
    close = np.linalg.norm(pos[nbrs.indices] - pos[rows], axis=1) < re
    foreign = np.bincount(rows[close & (role[nbrs.indices] != ROLE_UNKNOWN)], minlength=len(pos)) > 0
    assert np.count_nonzero(unknown & ~foreign) >= 3, "some rows must have only unknown neighbours"
    for coefficient in constants:
        matrix, dirichlet = fk.laplacian_matrix_hl(pos, role, phi, nbrs, re, coefficient)
        lap = fk.laplacian_hl(pos, phi, nbrs, re, coefficient)
        applied = matrix @ phi[unknown]
        scale = np.abs(lap).max()
        pure = (~foreign)[unknown]
        assert np.abs(applied[pure] - lap[unknown & ~foreign]).max() <= ROUND_OFF * scale
        sub = np.ascontiguousarray(pos[kept])
        lap_kept = fk.laplacian_hl(sub, phi[kept], fk.neighbours(sub, re), re, coefficient)
        assert np.abs(applied + dirichlet - lap_kept[unknown[kept]]).max() <= ROUND_OFF * scale


def test_matrix_is_symmetric_with_the_row_sums_of_its_weights(ppe_cloud):
    # catches: a diagonal that is not minus the sum of the row's pair weights over the non-excluded
    # neighbours (Dirichlet ones included), and pair weights that differ between i -> j and j -> i.
    # r_ij and r_ji are the same floating-point number, so the symmetry is exact
    pos, nbrs, re, role, _, constants = ppe_cloud
    n = len(pos)
    for coefficient in constants:
        matrix, dirichlet_of_ones = fk.laplacian_matrix_hl(pos, role, np.ones(n), nbrs, re, coefficient)
        assert abs(matrix - matrix.T).max() == 0.0
        assert np.all(matrix.diagonal() < 0.0)
        # A 1 + sum_{j Dirichlet} f_ij = 0: the diagonal holds every non-excluded neighbour
        residual = matrix @ np.ones(matrix.shape[0]) + dirichlet_of_ones
        assert np.abs(residual).max() <= ROUND_OFF * np.abs(matrix.diagonal()).max()
        assert np.count_nonzero(dirichlet_of_ones) > 0


@pytest.mark.parametrize("form", ["hl", "hl-normalised"])
def test_neumann_walls_with_hl_are_exact_for_hydrostatics(form):
    # catches: a Neumann wall term whose pair weights or constant are not those of the HL matrix
    # (the Eq. 6 term with an HL matrix, a wrong power of r, a lost constant, a sign). With the
    # solids out of the PPE, the HL rows of the fluid (matrix times the fluid pressure, plus the
    # Dirichlet part, plus the known wall term) must equal the HL Laplacian of the hydrostatic field
    # over all particles. Tolerance: rounding of sums of O(30) terms (1e-12 relative to one pair's
    # contribution C re/l0^3 rho g l0 times the neighbour count's order)
    pos, kind, p, row = tank_lattice()
    gravity = np.array([0.0, -9.81])
    re = 4.0 * L0
    nbrs = fk.neighbours(pos, re)
    published, normalised = coefficients(2, 4.0, L0)
    coefficient = published if form == "hl" else normalised
    role = np.where(kind == KIND_FLUID, ROLE_UNKNOWN, ROLE_EXCLUDED).astype(np.int64)
    role[row == 10] = ROLE_DIRICHLET  # the surface row carries its hydrostatic pressure
    matrix, dirichlet = fk.laplacian_matrix_hl(pos, role, p, nbrs, re, coefficient)
    unknown = role == ROLE_UNKNOWN
    term = fk.neumann_wall_term_hl(pos, kind, gravity, 1000.0, nbrs, re, coefficient)
    rows = matrix @ p[unknown] + dirichlet + term[unknown]
    full = fk.laplacian_hl(pos, p, nbrs, re, coefficient)[unknown]
    scale = coefficient * re / L0**3 * 1000.0 * 9.81 * L0 * 30
    assert np.abs(term[unknown]).max() > 0.01 * scale  # the wall term is not trivially zero
    assert np.abs(rows - full).max() <= 1e-12 * scale
    assert np.all(term[kind != KIND_FLUID] == 0.0)


# --- the solver ---------------------------------------------------------------------------------

@pytest.mark.parametrize("wall_pressure", ["ppe", "neumann"])
def test_steps_with_hl_normalised_stay_near_hydrostatic(wall_pressure, monkeypatch):
    # catches: a step that assembles the Eq. 6 matrix or wall term despite laplacian = hl-normalised
    # (those kernels are made to fail), the wrong HL constant in the step, and an HL PPE that does
    # not hold the column: ten steps (10 ms) of the built-in still tank at dx = H/10 from rest. The
    # fluid pressure must lie within rho g l0 of rho g (H - z) in RMS and within 2 rho g l0 at every
    # particle: the Dirichlet condition p = 0 sits at the centres of the surface particles, so the
    # head is known to one spacing, and the first steps' transient and the wall layers add up to
    # another (measured with cmps-hs at this dx: RMS 0.032, worst 0.089 rho g H, l0/H = 0.1)
    case = builtin_case("hydrostatic")  # H = 0.2 m
    depth, dx = 0.2, 0.02

    def eq6_kernel(*_args, **_kwargs):
        raise AssertionError("laplacian = hl-normalised must not assemble the Eq. 6 Laplacian")

    monkeypatch.setattr(fk, "laplacian_matrix", eq6_kernel)
    monkeypatch.setattr(fk, "neumann_wall_term", eq6_kernel)
    sim = Simulation(case, method_options("cmps-hs", {"laplacian": "hl-normalised", "wall_pressure": wall_pressure}),
                     dx)
    assert sim.stages.laplacian.coefficient == fk.hl_normalised_coefficient(2, 4.0 * dx, fk.lattice_inverse_distance_sum(2, 4.0, dx))
    for _ in range(10):
        sim.step()
    nf = sim.n_fluid
    rho_g = case.rho * 9.81
    error = (sim.particles.p[:nf] - rho_g * (depth - sim.particles.pos[:nf, 1])) / (rho_g * dx)
    assert math.sqrt(float(np.mean(error**2))) <= 1.0
    assert np.abs(error).max() <= 2.0


def test_the_published_form_is_wired_to_its_constant():
    case = builtin_case("hydrostatic")
    sim = Simulation(case, method_options("cmps-hs", {"laplacian": "hl"}), case.dx)
    n0, lam = fk.reference_lattice(2, 4.0, case.dx)
    assert sim.stages.laplacian.coefficient == fk.hl_coefficient(2, n0)
    # and the default keeps Eq. 6's constant 2D/(lambda n0)
    assert Simulation(case, method_options("cmps-hs"), case.dx).stages.laplacian.coefficient == 2 * 2 / (n0 * lam)
